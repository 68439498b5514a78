"""The deployment as data: hybrid automaton, JSON/SpaceEx I/O, deployment files, schemas.

Modules: :mod:`verify.model.automaton` (automaton, expressions, JSON), :mod:`verify.model.spaceex`
(SpaceEx export and reader), :mod:`verify.model.closed_form` (closed-form SpaceEx text),
:mod:`verify.model.deployfile` (deployment files), :mod:`verify.model.schema` (a small JSON Schema
validator), :mod:`verify.model.certificate_schema` (the schema of ``certificate.json``).
Nothing is imported here: import the module you need.
"""
