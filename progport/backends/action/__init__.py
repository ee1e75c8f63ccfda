"""Action backends: ``heuristic`` and ``transporter``, registered in ``ACTION``."""

from progport.backends.action.base import ACTION, ActionBackend, ActionRequest, ActionResult, create_action

__all__ = ["ACTION", "ActionBackend", "ActionRequest", "ActionResult", "create_action"]
