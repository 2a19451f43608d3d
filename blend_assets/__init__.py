"""The standard character at run time: its rig and mesh (``skeleton``, ``character``,
``character_data``), the 4 body-shape keys and 7 walk actions (``gait_kinematics``, ``motion``,
through ``_action_api`` on Blender 4.5 and 5.0), the typed character request (``spec``), the
walk on a user's own rig (``retarget``, ``bone_map``, ``bvh``), and the bundled assets
(``gait_character.blend``, ``standard_models.json``).  This is what the extension vendors.

The build-time factory that makes the assets (the virtual studio, the asset build, the camera
calibration) is :mod:`blend_assets.factory`; ``python3 build.py assets`` rebuilds them."""
