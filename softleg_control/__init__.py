"""softleg control: leg model, Eigenmanifold, estimation, controller, recording and analysis."""

from softleg_control.compiled_cache import use_source_keyed_cache

use_source_keyed_cache()   # before any kernel is decorated: a cache that is never stale
