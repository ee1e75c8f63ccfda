"""The simulated tabletop benchmark: PyBullet world, tasks, oracles, renderers and datasets.

Import submodules directly (``progport.tasks.env``, ``progport.tasks.base``); this package imports
nothing heavy so ``progport --help`` stays fast.
"""
