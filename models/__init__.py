"""The MJCF model folder, installed as the package data ``platform_sim.models``.

This file only makes the folder a regular package (setup.py maps it under
``platform_sim``), so that ``importlib.resources`` finds the XML files in wheels and in
editable installs alike; the folder itself is plain MJCF, read by MuJoCo without Python.
"""
