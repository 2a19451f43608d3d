"""The build-time factory of the standard models: the virtual capture studio (``studio``,
``studio_config``), the asset build (``build``: the character ``.blend`` and
``standard_models.json``), the camera calibration (``calibrate``) and the motion check against
motion capture (``check_motion``).  Run from the repository (``python3 build.py assets`` /
``calibrate``); never shipped in the extension, which vendors only the run-time character."""
