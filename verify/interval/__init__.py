"""Vectorized interval arithmetic with outward rounding, and enclosures of a cell's field.

Modules: :mod:`verify.interval.arithmetic` (:class:`Interval`, :class:`GradInterval`, outward
rounding, mean-value forms) and :mod:`verify.interval.field` (the field pipeline: the interval
twin of the float closed forms of :mod:`potnav.diskmap`, :mod:`potnav.potential`, :mod:`potnav.cell`).
"""

from verify.interval.arithmetic import (
    GradInterval,
    Interval,
    mean_value,
    round_down,
    round_up,
    select_branches,
    sin_cos,
    sin_cos_any,
)
from verify.interval.field import (  # noqa: F401
    enclose, field_enclosure, field_pipeline, field_pipeline_pair, field_pipeline_seeded,
    FieldEnclosure, multiplier_pipeline, scaled_unit, speed_pipeline,
)

__all__ = [
    'GradInterval', 'Interval', 'mean_value', 'round_down', 'round_up', 'select_branches',
    'sin_cos', 'sin_cos_any', 'enclose', 'field_enclosure', 'field_pipeline',
    'field_pipeline_pair', 'field_pipeline_seeded', 'FieldEnclosure', 'multiplier_pipeline',
    'scaled_unit', 'speed_pipeline',
]
