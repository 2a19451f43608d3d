"""The standard character, its 4 body-shape keys and 7 walk actions, the virtual capture
studio, and the standard models' measured feature vectors.  Rebuilt by ``python3 build.py assets``."""
