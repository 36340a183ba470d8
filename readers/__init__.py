"""Log readers: every supported input becomes one time-ordered stream of the project's records.

``open_log(paths)`` is the front door; see ``readers.open``.
"""
from readers.open import choose_topic, open_log

__all__ = ["open_log", "choose_topic"]
