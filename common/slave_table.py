"""What the project's pythonfmu slaves share (a mixin; no physics): declared parameters as
FMU parameters, and fast FMI get/set.

pythonfmu's ``Fmi2Slave.get_real`` and friends loop over the value references with an
``isinstance`` check and a getter lambda per variable.  :class:`TableAccess` looks the
getters and setters up in tables built once per instance; a value reference that is not of
the asked type falls through to pythonfmu's own code, so the errors stay the same.
"""
from pythonfmu import Fmi2Causality, Fmi2Variability
from pythonfmu.variables import Integer, Real


class TableAccess:
    """Mixin before ``Fmi2Slave``: call :meth:`_build_tables` at the end of ``__init__``;
    ``_ready()`` says whether the fast getters may be used (the core object exists)."""

    def _ready(self) -> bool:
        raise NotImplementedError

    def _register_parameters(self, parameters, make_setter) -> None:
        """Each declared parameter (``name``, ``unit``, ``default``, ``description``,
        ``integer``) as a fixed FMU parameter starting at its default; ``make_setter(prm)``
        gives the setter that checks the value."""
        for prm in parameters:
            setattr(self, prm.name, prm.default)
            kind = Integer if prm.integer else Real
            self.register_variable(kind(
                prm.name, causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed,
                start=prm.default, description=f"{prm.description} [{prm.unit}]", setter=make_setter(prm)))

    def _build_tables(self, fast: dict) -> None:
        """Per value reference: the getter (``fast[name]`` when given, else the registered
        getter cast to the FMI type) and the setter of each Real and Integer variable."""
        self._get_r, self._get_i, self._set_r, self._set_i = {}, {}, {}, {}
        for vr, v in self.vars.items():
            if isinstance(v, Real):
                get, put, cast = self._get_r, self._set_r, float
            elif isinstance(v, Integer):
                get, put, cast = self._get_i, self._set_i, int
            else:
                continue
            get[vr] = fast.get(v.name) or (lambda g=v.getter, c=cast: c(g()))
            if v.setter is not None:
                put[vr] = v.setter

    def _get(self, table, vrs, fallback):
        if self._ready():
            try:
                return [table[vr]() for vr in vrs]
            except KeyError:           # not of this type: pythonfmu's own error
                pass
        return fallback(vrs)

    def _set(self, table, vrs, values, fallback):
        for vr, value in zip(vrs, values):
            f = table.get(vr)
            if f is None:
                fallback([vr], [value])          # raises pythonfmu's error
            else:
                f(value)

    def get_real(self, vrs):
        return self._get(self._get_r, vrs, super().get_real)

    def get_integer(self, vrs):
        return self._get(self._get_i, vrs, super().get_integer)

    def set_real(self, vrs, values):
        self._set(self._set_r, vrs, values, super().set_real)

    def set_integer(self, vrs, values):
        self._set(self._set_i, vrs, values, super().set_integer)
