"""Vectorized interval arithmetic with outward rounding and enclosures of a cell's field.
"""

from verify.interval.arithmetic import (  # noqa: F401
    FieldEnclosure, GradInterval, Interval, enclose, field_enclosure, field_pipeline,
    field_pipeline_pair, field_pipeline_seeded, mean_value, multiplier_pipeline, scaled_unit,
    sin_cos, sin_cos_any, speed_pipeline,
)

__all__ = [
    'FieldEnclosure', 'GradInterval', 'Interval', 'enclose', 'field_enclosure',
    'field_pipeline', 'field_pipeline_pair', 'field_pipeline_seeded', 'mean_value',
    'multiplier_pipeline', 'scaled_unit', 'sin_cos', 'sin_cos_any', 'speed_pipeline',
]
