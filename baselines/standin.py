"""Re-export: the stand-in task lives in `curious_bench.tasks.standin` (registered as
`PointPush-Standin-v1`); learner tests import it from here for brevity."""

from curious_bench.tasks.standin import *  # noqa: F401,F403
from curious_bench.tasks.standin import (  # noqa: F401
    BOX_HIGH,
    BOX_LOW,
    DEFAULT_MODULES,
    MAX_DISPLACEMENT,
    PUSH_RADIUS,
    PointPushStandin,
    StandinConfig,
    StandinState,
)
