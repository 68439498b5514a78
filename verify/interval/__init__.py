"""Vectorized interval arithmetic with outward rounding, and enclosures of a cell's field.

Modules: :mod:`verify.interval.arithmetic` (:class:`Interval`, outward rounding),
:mod:`verify.interval.gradient` (:class:`GradInterval`, mean-value forms) and :mod:`verify.interval.field` (the field pipeline: the interval
twin of the float closed forms of :mod:`potnav.diskmap`, :mod:`potnav.potential`, :mod:`potnav.cell`).
"""

from verify.interval.arithmetic import (
    Interval,
    fresh_interval,
    round_down,
    round_up,
    sin_cos,
    sin_cos_any,
)
from verify.interval.gradient import GradInterval, box_offsets, mean_value, mean_value_offsets, select_branches
from verify.interval.field import (  # noqa: F401
    enclose, field_enclosure, field_pipeline, field_pipeline_pair, field_pipeline_seeded,
    FieldEnclosure, multiplier_pipeline, scaled_unit, speed_pipeline,
)

__all__ = [
    'GradInterval', 'Interval', 'box_offsets', 'fresh_interval', 'mean_value', 'mean_value_offsets', 'round_down',
    'round_up', 'select_branches',
    'sin_cos', 'sin_cos_any', 'enclose', 'field_enclosure', 'field_pipeline',
    'field_pipeline_pair', 'field_pipeline_seeded', 'FieldEnclosure', 'multiplier_pipeline',
    'scaled_unit', 'speed_pipeline',
]
