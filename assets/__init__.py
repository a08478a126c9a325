"""glasstwin's robot and chamber models (MJCF) and their meshes, installed as package data.

robots/    one model per shipped robot type, and examples/ of a third-party-style model
chambers/  the loader, process chamber and unloader stages
meshes/    visual meshes, written by scripts/make_meshes.py

docs/assets.md states the names a robot model must have; glasstwin.scene.assets checks them.
"""
