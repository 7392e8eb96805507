"""The thin Rerun layer of the twin; the implementation lives in `semantic_twin.viz` (one concept per module)."""

from .viz import *  # noqa: F401,F403
from .viz import __all__  # noqa: F401
from .app.demo import DemoSummary, new_recording, record_demo  # noqa: F401
