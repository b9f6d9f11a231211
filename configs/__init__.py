"""YAML data shipped with rough-terrain-gym: rover parameters, terrain scenarios, hyperparameters.

A package only so that ``importlib.resources.files("rough_terrain_gym.configs")`` finds the files both in a clone
and after a non-editable install.
"""
