"""Transporter action networks fused with grounding maps (ProgramPort Sec. 3.2, Eq. 4-5, App. A.5).

Modules: ``config`` (profiles), ``networks``/``pick``/``place``/``model`` (Q_pick, Q_place), ``loss``,
``augment``, ``preprocess``/``inference`` (tensors <-> poses), ``model_io`` (checkpoints, summary),
``trainer`` (``train(...)``), ``synthetic`` (a sanity task) and ``backend`` (action backend
``transporter``). Submodules import torch; this package module does not.
"""

from progport.requirements import check_installed

check_installed("torch", "the transporter action backend")
