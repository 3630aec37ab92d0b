"""The result of a closed-loop simulation, shared by every engine."""

from __future__ import annotations

import dataclasses

import control as ct
import numpy as np

from ..errors import deprecated
from .metrics import error_metrics, window_start

__all__ = ["SimulationResult", "package_result", "load_result", "result_file"]

#: The ``format`` field of a saved result.
RESULT_FORMAT = "manipctl-result-1"

#: The arrays of a saved result, besides its ``meta`` entry (JSON).
_ARRAYS = ("t", "q", "dq", "qd", "dqd", "u", "controller_states",
           "disturbance", "response_outputs", "response_states",
           "response_inputs")


@dataclasses.dataclass(repr=False)
class SimulationResult:
    """The outcome of :func:`simulate`.

    Attributes
    ----------
    t : ndarray, shape (N,)
        Time in s.
    q, dq : ndarray, shape (2, N)
        Joint angles (rad) and velocities (rad/s) of the true arm.
    qd, dqd : ndarray, shape (2, N)
        Reference and its derivative.
    u : ndarray, shape (2, N)
        Joint torque in N m (held value for a sampled controller).
    controller_states : ndarray, shape (k, N)
        The controller's states: ``z`` for (a), ``dhat`` for (b), none for (c).
    controller_state_names : list of str
        Their names, e.g. ``['dhat1', 'dhat2']``.
    law_name : str
        The law's name (its old name ``controller`` still reads, with a
        ManipctlDeprecationWarning, for one release).
    gains : dict
        The complete gain set used.
    disturbance : ndarray, shape (2,)
        The constant disturbance (torque in N m, or delta in rad/s^2 when
        ``disturbance_mode = 'acceleration'``).
    response : control.TimeResponseData
        The same run as python-control's response object.
    diverged : bool
        True if the state bound was hit; the arrays end there.
    diverged_time : float or None
        Time at which the state bound was hit.
    nfev : int
        Right-hand-side evaluations spent.
    engine : str
        The engine that produced the result.
    engine_reason : str
        Why that engine ran it, in one line, when it was not the engine
        asked for by name: ``engine='auto'``'s choice
        (:func:`manipctl.sim.engine.choose_engine`), or why a fast run fell
        back to the block engine ('' otherwise).
    message : str
        The solver's message, or why the run diverged.
    scenario : Scenario or None
        The validated run (None for a result read back by
        :func:`load_result`, whose :attr:`record` describes it).
    """

    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    qd: np.ndarray
    dqd: np.ndarray
    u: np.ndarray
    controller_states: np.ndarray
    controller_state_names: list
    law_name: str
    gains: dict
    disturbance: np.ndarray
    response: object
    diverged: bool = False
    diverged_time: float | None = None
    nfev: int = 0
    engine: str = "block"
    message: str = ""
    engine_reason: str = ""
    scenario: object = None
    _record: dict = None

    def __getstate__(self):
        # a result crosses process boundaries (parallel reproduce, sweeps):
        # carry the record, not the scenario (its law holds functions)
        state = dict(self.__dict__)
        state["_record"] = self.record
        state["scenario"] = None
        state["_response"] = self.response
        return state

    @property
    def record(self):
        """Provenance: the full scenario and versions, commit, command line (dict).

        Built on first use (cheap runs stay cheap): see
        :func:`manipctl.provenance.scenario_record` and
        :func:`manipctl.provenance.provenance`.  ``provenance["law"]``
        names the law's dependency fingerprint (as a sweep's Dataset does),
        taken when the record is first built (a save, a copy to another
        process).
        """
        if self._record is None and self.scenario is not None:
            from ..laws.fingerprint import law_record
            from ..provenance import provenance, scenario_record
            prov = provenance()
            prov["law"] = law_record(self.scenario.law)
            self._record = {"scenario": scenario_record(self.scenario,
                                                        self.engine),
                            "provenance": prov}
        elif self._record is None:
            self._record = {}
        return self._record

    @property
    def controller(self):
        """The law's name: the old spelling of :attr:`law_name` (deprecated)."""
        deprecated("SimulationResult.controller", "SimulationResult.law_name")
        return self.law_name

    def __repr__(self):
        # a summary, as TimeResponseData and xarray print: the arrays are
        # one attribute away
        gains = ", ".join(f"{k}={v:g}" for k, v in self.gains.items())
        status = (f"diverged at t = {self.diverged_time:.4g} s"
                  if self.diverged else "completed")
        err = np.max(np.abs(self.error), axis=1) if self.t.size else []
        return (f"<SimulationResult {self.law_name!r} ({gains}) on "
                f"{self.n_joints} joints, engine {self.engine!r}: "
                f"{self.t.size} samples over [0, {self.t[-1]:.4g}] s, {status}; "
                f"max |error| per joint {np.round(err, 6).tolist()}; states "
                f"{', '.join(self.controller_state_names) or 'none'}>")

    @property
    def error(self):
        """Tracking error ``q - q_d`` (rad), shape (2, N)."""
        return self.q - self.qd

    @property
    def derror(self):
        """Velocity error ``q' - q_d'`` (rad/s), shape (2, N)."""
        return self.dq - self.dqd

    @property
    def n_joints(self):
        """Number of joints (int)."""
        return self.q.shape[0]

    def state(self, name):
        """The law's state vector `name` over time, e.g. ``res.state('z')``.

        Parameters
        ----------
        name : str
            One of the law's state names.

        Returns
        -------
        ndarray, shape (size, N)

        Raises
        ------
        ValueError
            If the law has no state of that name.
        """
        rows = [i for i, c in enumerate(self.controller_state_names)
                if c.rstrip("0123456789") == name]
        if not rows:
            have = sorted({c.rstrip("0123456789")
                           for c in self.controller_state_names})
            raise ValueError(
                f"the law {self.law_name!r} has no state {name!r}; its "
                f"states: {', '.join(have) or 'none'}")
        return self.controller_states[rows]

    @property
    def dhat(self):
        """The law's disturbance estimate ``dhat`` (N m), shape (n, N), else None."""
        names = [c.rstrip("0123456789") for c in self.controller_state_names]
        if "dhat" in names:
            return self.state("dhat")
        return None

    def summary(self, last=2.0):
        """Headline numbers of the run.

        Parameters
        ----------
        last : float
            Length in s of the final window for the steady error.

        Returns
        -------
        dict
            ``max_abs_error_last`` (per joint, over the last `last` s),
            ``peak_abs_u`` (per joint), ``diverged``.
        """
        # the window of the run's own last `last` s, diverged or not
        m = error_metrics(self.error, self.u, window_start(self.t, last))
        return {
            "max_abs_error_last": m["max_abs_error_last"].tolist(),
            "peak_abs_u": m["peak_abs_u"].tolist(),
            "diverged": self.diverged,
        }

    def to_csv(self, path):
        """Write the run as CSV, atomically (temporary file, then rename).

        Columns ``t,q1..qn,dq1..dqn,qd1..qdn,dqd1..dqdn,u1..un`` then
        the law's states (``z1,z2`` or ``dhat1,dhat2``, ...): the names of
        :mod:`manipctl.vocabulary`.

        Parameters
        ----------
        path : str or os.PathLike
            Destination file.

        Returns
        -------
        None
        """
        n = self.n_joints
        header = (["t"] + [f"q{i + 1}" for i in range(n)]
                  + [f"dq{i + 1}" for i in range(n)]
                  + [f"qd{i + 1}" for i in range(n)]
                  + [f"dqd{i + 1}" for i in range(n)]
                  + [f"u{i + 1}" for i in range(n)]
                  + list(self.controller_state_names))
        data = np.vstack([self.t, self.q, self.dq, self.qd, self.dqd, self.u,
                          self.controller_states]).T
        from .._io import atomic_write
        # atomic: an interruption never leaves a truncated CSV, and a
        # symlink at the target is replaced, not followed
        atomic_write(path, lambda fh: np.savetxt(
            fh, data, delimiter=",", header=",".join(header), comments="",
            fmt="%.10g"), mode="wb")

    def save(self, path):
        """Save the run to a ``.npz`` file that :func:`load_result` reads back.

        Every array is stored exactly (binary float64), with the scalars,
        the response's labels and the provenance record as JSON.  The file
        is written atomically (a temporary file in the same folder, then
        renamed), so an interrupted save never leaves a truncated result.

        Parameters
        ----------
        path : str or os.PathLike
            Destination, written exactly as given (``run.res`` writes
            ``run.res``); a name without a suffix gets ``.npz`` (``run``
            writes ``run.npz``), and :func:`load_result` applies the same
            rule, so a result saved under a name loads back under it (see
            :func:`result_file`).

        Returns
        -------
        str
            The path written.
        """
        import json
        path = result_file(path)
        meta = {
            "format": RESULT_FORMAT,
            "law_name": self.law_name, "gains": self.gains,
            "controller_state_names": list(self.controller_state_names),
            "diverged": bool(self.diverged),
            "diverged_time": self.diverged_time, "nfev": int(self.nfev),
            "engine": self.engine, "message": self.message,
            "engine_reason": self.engine_reason,
            "record": self.record,
            "response": {
                "output_labels": list(self.response.output_labels),
                "state_labels": list(self.response.state_labels),
                "input_labels": list(self.response.input_labels),
                "title": self.response.title,
                "sysname": self.response.sysname},
        }
        arrays = {name: np.asarray(getattr(self, name)) for name in
                  ("t", "q", "dq", "qd", "dqd", "u", "controller_states",
                   "disturbance")}
        arrays["response_outputs"] = np.asarray(self.response.outputs)
        arrays["response_states"] = np.asarray(self.response.states)
        arrays["response_inputs"] = np.asarray(self.response.inputs)
        from .._io import atomic_write
        atomic_write(path, lambda fh: np.savez(
            fh, meta=np.array(json.dumps(meta)), **arrays), mode="wb")
        return path

    def plot(self, **kwargs):
        """Paper-style figure of states and errors (see :func:`manipctl.plots.plot_states`).

        Parameters
        ----------
        **kwargs
            Passed to :func:`manipctl.plots.plot_states`.

        Returns
        -------
        matplotlib.figure.Figure
        """
        from ..plots import plot_states
        return plot_states(self, **kwargs)

    def plot_inputs(self, **kwargs):
        """Paper-style figure of the control inputs (see :func:`manipctl.plots.plot_inputs`).

        Parameters
        ----------
        **kwargs
            Passed to :func:`manipctl.plots.plot_inputs`.

        Returns
        -------
        matplotlib.figure.Figure
        """
        from ..plots import plot_inputs
        return plot_inputs(self, **kwargs)


class _Response:
    """What python-control's response object of a run is built from, lazily.

    ``ct.TimeResponseData`` checks and labels its arrays on construction
    (a good part of a fast run's cost); most results are never asked for
    it, so :attr:`SimulationResult.response` builds it on first use.
    """

    __slots__ = ("args",)

    def __init__(self, *args):
        self.args = args

    def build(self):
        t, x, u, qd, dqd, d, names, dname, controller, message = self.args
        n = qd.shape[0]
        inputs = np.repeat(d[:, None], t.size, axis=1)
        outputs = np.vstack([x[:2 * n], qd, dqd, u])
        labels = [f"{s}[{i}]" for s in ("q", "dq", "qd", "dqd", "tau")
                  for i in range(n)]
        return ct.TimeResponseData(
            t, outputs, x, inputs, output_labels=labels,
            state_labels=[f"{s}{i + 1}" for s in ("q", "dq")
                          for i in range(n)] + list(names),
            input_labels=[f"{dname}[{i}]" for i in range(n)],
            title=f"{controller} closed loop", sysname=controller,
            success=True, message=message)


def _get_response(self):
    value = self.__dict__.get("_response")
    if isinstance(value, _Response):
        value = self.__dict__["_response"] = value.build()
    return value


def _set_response(self, value):
    self.__dict__["_response"] = value


# python-control's response object, built on first use (the dataclass field
# `response` keeps its place in __init__; the property stores it)
SimulationResult.response = property(
    _get_response, _set_response,
    doc="The same run as python-control's ``control.TimeResponseData``.")


def package_result(scenario, t, x, u, nfev, engine, diverged_time=None,
                   message="", qd=None, dqd=None):
    """Assemble a :class:`SimulationResult` from engine arrays.

    Parameters
    ----------
    scenario : Scenario
        The run that was simulated.
    t : ndarray, shape (N,)
        Output times.
    x : ndarray, shape (4 + k, N)
        Arm states then controller states.
    u : ndarray, shape (2, N)
        Joint torques.
    nfev : int
        Right-hand-side evaluations spent.
    engine : str
        Engine name.
    diverged_time : float, optional
        Time the state bound was hit, if it was.
    message : str
        Solver message.
    qd, dqd : ndarray, shape (n, N), optional
        The reference and its velocity at `t`, if the engine has them
        (default: sampled from the scenario's reference).

    Returns
    -------
    SimulationResult
    """
    n = scenario.n_joints
    law = scenario.law
    if qd is None or dqd is None:
        qd, dqd, _ = scenario.reference.sample(t)
    names = law.column_names(n)
    if diverged_time is not None:
        message = (f"diverged: a state left +-{scenario.state_bound:g} at "
                   f"t = {diverged_time:.6g} s. {law.hint(scenario)}")
    d = scenario.disturbance
    dname = "d" if scenario.disturbance_mode == "torque" else "delta"
    response = _Response(t, x, u, qd, dqd, d, names, dname,
                         scenario.controller, message)
    return SimulationResult(
        t=t, q=x[:n], dq=x[n:2 * n], qd=qd, dqd=dqd, u=u,
        controller_states=x[2 * n:], controller_state_names=names,
        law_name=scenario.controller, gains=dict(scenario.gains),
        disturbance=d.copy(), response=response,
        diverged=diverged_time is not None, diverged_time=diverged_time,
        nfev=nfev, engine=engine, message=message, scenario=scenario)


def result_file(path):
    """The file a result named `path` is saved to and loaded from.

    The name itself when it has a suffix (``run.res``, ``out/run.npz``);
    with ``.npz`` added when it has none (``run`` is ``run.npz``, as
    :func:`numpy.savez` names it).  :meth:`SimulationResult.save` and
    :func:`load_result` both apply this one rule.

    Parameters
    ----------
    path : str or os.PathLike

    Returns
    -------
    str

    Raises
    ------
    ValueError
        If `path` names a folder (an existing one, or ends in a separator).
    """
    import os
    path = os.fspath(path)
    if not isinstance(path, str):
        raise TypeError(f"a result file name must be a str or os.PathLike, "
                        f"got {type(path).__name__}")
    # a folder is refused: the suffix rule would otherwise make ``out``
    # (a folder) name ``out.npz`` beside it, outside the folder named, and
    # ``out/`` the hidden file ``out/.npz``
    if os.path.isdir(path) or os.path.basename(path) in ("", ".", ".."):
        raise ValueError(f"a result file name must name a file, got the "
                         f"folder {path[-60:]!r}")
    return path if os.path.splitext(path)[1] else path + ".npz"


def load_result(path):
    """Read a run written by :meth:`SimulationResult.save`.

    Parameters
    ----------
    path : str or os.PathLike
        The name the result was saved under (see :func:`result_file`: a
        name without a suffix reads ``NAME.npz``).

    Returns
    -------
    SimulationResult
        Equal to the saved one, array for array.

    Raises
    ------
    ValueError
        If the file is missing or is not a saved manipctl result: damaged,
        truncated, foreign, or with an entry missing or of the wrong type
        or shape.  One message names the file and what is wrong; nothing in
        the file is evaluated (no pickles), and no entry is read before its
        size is checked against the file.

    Warns
    -----
    ManipctlDeprecationWarning
        For a file saved with the old key ``controller`` (now
        ``law_name``).
    """
    path = result_file(path)
    arrays, meta = _read_result(path)

    def bad(what):
        return ValueError(f"{path} is not a saved manipctl result: {what}")
    r = meta["response"]
    try:
        response = ct.TimeResponseData(
            arrays["t"], arrays["response_outputs"], arrays["response_states"],
            arrays["response_inputs"], output_labels=r["output_labels"],
            state_labels=r["state_labels"], input_labels=r["input_labels"],
            title=r["title"], sysname=r["sysname"], success=True,
            message=meta["message"])
    except Exception as exc:  # a foreign file python-control refuses
        raise bad(f"its response does not fit together "
                  f"({type(exc).__name__}: {_short(exc)})") from None
    return SimulationResult(
        t=arrays["t"], q=arrays["q"], dq=arrays["dq"], qd=arrays["qd"],
        dqd=arrays["dqd"], u=arrays["u"],
        controller_states=arrays["controller_states"],
        controller_state_names=meta["controller_state_names"],
        law_name=meta["law_name"], gains=meta["gains"],
        disturbance=arrays["disturbance"], response=response,
        diverged=meta["diverged"], diverged_time=meta["diverged_time"],
        nfev=meta["nfev"], engine=meta["engine"], message=meta["message"],
        engine_reason=meta.get("engine_reason", ""),
        _record=meta["record"])


def _short(exc, limit=80):
    text = " ".join(str(exc).split())
    return text if len(text) <= limit else text[:limit] + "..."


def _read_result(path):
    """The checked arrays and metadata of the result file `path`.

    Every way a file can be wrong -- missing, not a zip archive, an entry
    missing, extra, damaged (CRC), truncated, of another dtype or shape, a
    metadata field of the wrong type -- is one ValueError naming the file.
    """
    import json
    import zipfile

    from .._validate import quote

    def bad(what):
        return ValueError(f"{path} is not a saved manipctl result: {what}")
    try:
        archive = zipfile.ZipFile(path)
    except FileNotFoundError:
        raise bad("no such file") from None
    except OSError as exc:
        raise bad(exc.strerror or _short(exc)) from None
    except Exception as exc:  # BadZipFile, and what a damaged directory raises
        raise bad(f"not a .npz archive ({_short(exc)})") from None
    with archive:
        try:
            names = archive.namelist()
        except Exception as exc:
            raise bad(f"not a .npz archive ({_short(exc)})") from None
        wanted = {f"{key}.npy" for key in ("meta",) + _ARRAYS}
        extra = sorted(set(names) - wanted)
        if extra:
            raise bad(f"unexpected entry {quote(extra[0])}")
        if len(set(names)) != len(names):
            raise bad("an entry appears twice")
        missing = [key for key in ("meta",) + _ARRAYS
                   if f"{key}.npy" not in names]
        if missing:
            raise bad(f"entry {missing[0]!r} is missing")
        raw = {key: _read_entry(archive, key, bad) for key in ("meta",) + _ARRAYS}
    meta = raw.pop("meta")
    if meta.dtype.kind != "U" or meta.shape != ():
        raise bad("entry 'meta' is not a text")
    try:
        meta = json.loads(str(meta[()]))
    except (ValueError, RecursionError) as exc:
        raise bad(f"entry 'meta' is not JSON ({_short(exc)})") from None
    if not isinstance(meta, dict):
        raise bad("entry 'meta' is not a JSON object")
    if meta.get("format") != RESULT_FORMAT:
        raise bad(f"format {quote(meta.get('format'))}, expected "
                  f"{RESULT_FORMAT!r}")
    if "law_name" not in meta and "controller" in meta:
        # a file saved before the field was renamed (its old key): read for
        # one release, with the package's warning for an old spelling
        # (stacklevel: the caller of load_result)
        deprecated(f"{path}: the key 'controller'", "'law_name'",
                   stacklevel=4)
        meta["law_name"] = meta.pop("controller")
    _check_meta(meta, bad)
    for key, arr in raw.items():
        if arr.dtype.kind != "f" or arr.dtype.itemsize != 8:
            raise bad(f"entry {key!r} holds {arr.dtype}, not float64")
    t = raw["t"]
    if t.ndim != 1 or t.size == 0 or not np.all(np.isfinite(t)) \
            or np.any(np.diff(t) < 0):
        raise bad("entry 't' is not a non-empty increasing array of times")
    n = raw["disturbance"].size
    if raw["disturbance"].shape != (n,) or n == 0:
        raise bad("entry 'disturbance' is not a vector")
    rows = {"q": n, "dq": n, "qd": n, "dqd": n, "u": n,
            "controller_states": len(meta["controller_state_names"]),
            "response_outputs": len(meta["response"]["output_labels"]),
            "response_states": len(meta["response"]["state_labels"]),
            "response_inputs": len(meta["response"]["input_labels"])}
    for key, m in rows.items():
        if raw[key].shape != (m, t.size):
            raise bad(f"entry {key!r} has shape {raw[key].shape}, expected "
                      f"{(m, t.size)}")
    return {k: np.asarray(v, dtype=float) for k, v in raw.items()}, meta


def _read_entry(archive, key, bad):
    """One ``.npy`` entry, its header checked against its size before reading."""
    import os
    import zipfile
    fmt = np.lib.format
    try:
        info = archive.getinfo(f"{key}.npy")
        if info.compress_type == zipfile.ZIP_STORED and \
                info.file_size > os.path.getsize(archive.filename):
            # a forged size: never allocate what the file cannot hold
            raise ValueError(f"it claims {info.file_size} bytes, more than "
                             "the file holds")
        with archive.open(info) as fh:
            version = fmt.read_magic(fh)
            if version == (1, 0):
                shape, fortran, dtype = fmt.read_array_header_1_0(fh)
            elif version == (2, 0):
                shape, fortran, dtype = fmt.read_array_header_2_0(fh)
            else:
                raise ValueError(f"unsupported .npy version {version}")
            if dtype.hasobject or dtype.kind not in "fU":
                raise ValueError(f"holds {dtype}, not float64 or text")
            nbytes = int(np.prod(shape, dtype=object)) * dtype.itemsize
            left = info.file_size - fh.tell()
            if nbytes != left:
                raise ValueError(f"its header promises {nbytes} bytes of "
                                 f"data, it has {left}")
            data = fh.read(nbytes)
            if len(data) != nbytes or fh.read(1):
                raise ValueError("truncated")
    except Exception as exc:  # a damaged entry: any of a dozen exceptions
        raise bad(f"entry {key!r} is damaged ({_short(exc)})") from None
    arr = np.frombuffer(data, dtype=dtype)
    return arr.reshape(shape, order="F" if fortran else "C")


def _check_meta(meta, bad):
    """Refuse metadata fields of the wrong type (one message naming the field)."""
    def is_text(v):
        return isinstance(v, str)

    def is_real(v):
        return isinstance(v, (int, float)) and not isinstance(v, bool)

    def texts(v):
        return isinstance(v, list) and all(map(is_text, v))
    checks = {
        "law_name": is_text,
        "gains": lambda v: isinstance(v, dict) and all(map(is_real, v.values())),
        "controller_state_names": texts,
        "diverged": lambda v: isinstance(v, bool),
        "diverged_time": lambda v: v is None or is_real(v),
        "nfev": lambda v: isinstance(v, int) and not isinstance(v, bool) and v >= 0,
        "engine": is_text, "message": is_text,
        "record": lambda v: isinstance(v, dict),
        "response": lambda v: isinstance(v, dict),
    }
    for key, ok in checks.items():
        if key not in meta:
            raise bad(f"metadata field {key!r} is missing")
        if not ok(meta[key]):
            raise bad(f"metadata field {key!r} has the wrong type")
    if not is_text(meta.get("engine_reason", "")):  # optional: older files
        raise bad("metadata field 'engine_reason' has the wrong type")
    r = meta["response"]
    for key, ok in (("output_labels", texts), ("state_labels", texts),
                    ("input_labels", texts),
                    ("title", lambda v: v is None or is_text(v)),
                    ("sysname", lambda v: v is None or is_text(v))):
        if key not in r or not ok(r[key]):
            raise bad(f"metadata field 'response.{key}' is missing or has the "
                      "wrong type")
