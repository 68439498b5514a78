r"""verify: analysis of a potnav deployment, the only layer that sees both :mod:`potnav` and :mod:`reports`.

Entry points, imported on first use (``import verify`` loads nothing else; no side effects):

=========================  ==================================================================
:mod:`verify.certify`      ``certify(path, ...)``: every check of a free space or deployment
                           file -> the certificate (dict); ``from verify.certify import certify``
                           (the function is not re-exported here: the name is its subpackage's)
:func:`load_input`         a free space or deployment file as a :class:`DeploymentSpec`
:func:`write_certificate`  ``certificate.json`` (validated against its schema)
:func:`gain_bound`         sound minimum gain K of a cell (:class:`GainBound`)
:func:`edecay_certificate`  Lemma 3.4 by the velocity-error route (:class:`EDecayCertificate`)
:func:`estimate_savable`   savable-set estimate under speed and acceleration limits
:func:`run_claim`          fuzz one of :data:`CLAIMS` (:class:`ClaimReport`)
:func:`build_automaton`    the hybrid automaton of a deployment (:class:`Automaton`);
                           :func:`automaton_to_json`, :func:`automaton_from_json`,
                           :func:`write_spaceex`, :func:`parse_spaceex`
:func:`run_order_checks`   the order and geometry checks of a deployment
:class:`Status`            the one status vocabulary; :class:`Result` the protocol
                           (``status``, ``holds``, ``to_dict``) of :class:`CheckResult` and the rest
=========================  ==================================================================

The module map and the data flow are in ``docs/architecture.md``.

>>> import verify
>>> verify.Status.PROVEN, verify.gain_bound.__module__
('proven', 'verify.gain.bound')
"""

from importlib import import_module

_WHERE = {
    "load_input": "verify.certify.driver",
    "write_certificate": "verify.certify.document",
    "CellTask": "verify.certify.cells",
    "gain_bound": "verify.gain.bound",
    "GainBound": "verify.gain.bound",
    "edecay_certificate": "verify.edecay.certificate",
    "EDecayCertificate": "verify.edecay.certificate",
    "estimate_savable": "verify.savable.estimate",
    "SavableReport": "verify.savable.estimate",
    "run_claim": "verify.lemmas.runner",
    "ClaimReport": "verify.lemmas.runner",
    "CLAIMS": "verify.lemmas.claims",
    "build_automaton": "verify.model.automaton",
    "Automaton": "verify.model.automaton",
    "automaton_to_json": "verify.model.automaton_json",
    "automaton_from_json": "verify.model.automaton_json",
    "write_spaceex": "verify.model.spaceex",
    "parse_spaceex": "verify.model.spaceex",
    "DeploymentSpec": "verify.model.deployfile",
    "run_order_checks": "verify.checks.order",
    "Status": "verify.result",
    "Result": "verify.result",
    "CheckResult": "verify.result",
}

__all__ = list(_WHERE)


def __getattr__(name: str):
    """Import a public name on first use."""
    try:
        module = _WHERE[name]
    except KeyError:
        raise AttributeError(f"module 'verify' has no attribute {name!r}") from None
    value = getattr(import_module(module), name)
    globals()[name] = value
    return value


def __dir__():
    """Return the public names (``__all__``)."""
    return sorted(__all__)
