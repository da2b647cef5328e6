"""The main job: the whole paper, end to end, on the embedded defaults (``yieldao demo``)."""
from .demo import DemoSettings, run_demo

__all__ = ["DemoSettings", "run_demo"]
