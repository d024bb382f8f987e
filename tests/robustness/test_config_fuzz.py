"""Wrong and fuzzed configurations always give ConfigError with the key path, and
``tfdaemon check-config -c bad.yaml`` exits non-zero (2) without a traceback.

* targeted mistakes: wrong types, unknown keys, a missing DBC, a signal absent from the
  DBC, negative parameters, missing required keys, a non-mapping document;
* every leaf of config/tfdaemon.yaml replaced by a mapping (a wrong type for every
  scalar), every mapping given an unknown key: the error names exactly that key path;
* random character-level mutations of the YAML text: either a valid Config or a
  ConfigError, never another exception.
"""

from __future__ import annotations

import copy
import random
from collections.abc import Iterator
from typing import Any

import pytest
import yaml

from tfdaemon.config import parse_config
from tfdaemon.errors import ConfigError

from .conftest import REF_CONFIG

BASE_TEXT = REF_CONFIG.read_text()
BASE = yaml.safe_load(BASE_TEXT)
BASE_DIR = REF_CONFIG.parent


def _parse(doc: Any):
    return parse_config(yaml.safe_dump(doc, sort_keys=False), base_dir=BASE_DIR)


def _set(doc: dict, path: tuple, value: Any) -> dict:
    d = copy.deepcopy(doc)
    cur = d
    for k in path[:-1]:
        cur = cur[k]
    if value is _DELETE:
        del cur[path[-1]]
    else:
        cur[path[-1]] = value
    return d


_DELETE = object()

TARGETED = [
    (("vehicle", "mass_kg"), -1600.0, "vehicle.mass_kg"),
    (("vehicle", "wheel_radius_m"), 0, "vehicle.wheel_radius_m"),
    (("tire", "mu_s"), "high", "tire.mu_s"),
    (("band", "dtheta_max"), -2.0, "band.dtheta_max"),
    (("observer", "gamma1"), -200.0, "observer.gamma1"),
    (("observer", "max_substep_s"), 5.0, "observer.max_substep_s"),
    (("rules", "jump_trigger_samples"), "three", "rules.jump_trigger_samples"),
    (("rules", "stale_timeout_s"), -0.1, "rules.stale_timeout_s"),
    (("rules", "latch"), "yes please", "rules.latch"),
    (("metrics", "port"), -5, "metrics.port"),
    (("queue_size",), 0, "queue_size"),
    (("bus",), [1, 2], "bus"),
    (("bus", "channel"), ["can0"], "bus.channel"),  # an int is a PCAN index: valid
    (("dbc",), "/nonexistent/dir/car.dbc", "dbc"),
    (("signals", "speed", "FL", "signal"), "WHEEL_SPEED_XX", "signals.speed.FL.signal"),
    (("signals", "speed", "FL", "message"), "NO_SUCH_MSG", "signals.speed.FL.message"),
    (("signals", "speed", "FL", "unit"), "furlongs/fortnight", "signals.speed.FL.unit"),
    (("signals", "integrity", "ABS_WHEEL_SPEEDS_F", "counter"), "NOPE",
     "signals.integrity.ABS_WHEEL_SPEEDS_F.counter"),
    (("observer", "bogus_key"), 1, "observer.bogus_key"),
    (("no_such_top_key",), {"a": 1}, "no_such_top_key"),
    (("signals",), _DELETE, "signals"),
]


@pytest.mark.parametrize(("path", "value", "key"), TARGETED, ids=[t[2] for t in TARGETED])
def test_targeted_mistakes_name_their_key(path, value, key) -> None:
    with pytest.raises(ConfigError) as ei:
        _parse(_set(BASE, path, value))
    assert any(p.startswith(key + " ") or p.startswith(key + ":") for p in ei.value.problems), (
        ei.value.problems)


def _leaves(d: Any, path: tuple = ()) -> Iterator[tuple]:
    if isinstance(d, dict):
        yield path  # the mapping itself
        for k, v in d.items():
            yield from _leaves(v, (*path, k))
    else:
        yield path


ALL_PATHS = [p for p in _leaves(BASE) if p]


def test_every_key_given_a_wrong_type_is_reported_by_path() -> None:
    """Each key of the reference file replaced by a mapping (or a mapping by a number)."""
    missed = []
    for path in ALL_PATHS:
        cur = BASE
        for k in path:
            cur = cur[k]
        bad: Any = 12345 if isinstance(cur, dict) else {"zz": [1]}
        try:
            _parse(_set(BASE, path, bad))
        except ConfigError as err:
            dotted = ".".join(str(k) for k in path)
            if not any(p.startswith(dotted) for p in err.problems):
                missed.append((dotted, err.problems))
        else:
            missed.append((".".join(map(str, path)), "accepted"))
    assert not missed, missed


def test_unknown_key_in_every_mapping_is_reported_by_path() -> None:
    missed = []
    for path in [(), *[p for p in ALL_PATHS if isinstance(_get(BASE, p), dict)]]:
        try:
            _parse(_set(BASE, (*path, "zz_unknown"), 1))
        except ConfigError as err:
            dotted = ".".join(str(k) for k in (*path, "zz_unknown"))
            if not any(p.startswith(dotted) for p in err.problems):
                missed.append((dotted, err.problems))
        else:
            missed.append((path, "accepted"))
    assert not missed, missed


def _get(d: Any, path: tuple) -> Any:
    for k in path:
        d = d[k]
    return d


@pytest.mark.parametrize("seed", range(3))
def test_random_text_mutations_give_config_or_config_error(seed) -> None:
    rng = random.Random(seed)
    alphabet = ":-[]{}#&*!|>'\"%@`,?\t \n0123456789abcxyz.\x00\u00e9"
    bad = 0
    for _ in range(40):
        text = list(BASE_TEXT)
        for _ in range(rng.randint(1, 6)):
            op = rng.randrange(3)
            k = rng.randrange(len(text))
            if op == 0:
                text[k] = rng.choice(alphabet)
            elif op == 1:
                text.insert(k, rng.choice(alphabet))
            else:
                del text[k]
        try:
            parse_config("".join(text), base_dir=BASE_DIR)
        except ConfigError as err:
            bad += 1
            assert err.problems and all(isinstance(p, str) and p for p in err.problems)
    assert bad > 0


def test_check_config_cli_exits_2_without_traceback(tmp_path, capsys) -> None:
    from tfdaemon.cli import main

    doc = _set(BASE, ("vehicle", "mass_kg"), -1.0)
    doc = _set(doc, ("signals", "speed", "RR", "signal"), "WHEEL_SPEED_QQ")
    doc["dbc"] = str((BASE_DIR / BASE["dbc"]).resolve())
    cases = {
        "bad.yaml": yaml.safe_dump(doc),
        "syntax.yaml": "bus: [unclosed\n  channel: can0\n",
        "list.yaml": "- a\n- b\n",
        "empty.yaml": "",
        "binary.yaml": None,
    }
    for name, text in cases.items():
        p = tmp_path / name
        if text is None:
            p.write_bytes(bytes(range(256)) * 4)
        else:
            p.write_text(text)
        code = main(["check-config", "-c", str(p)])
        out, err = capsys.readouterr()
        assert code == 2, (name, code, out, err)
        assert "Traceback" not in err and "Traceback" not in out
        assert err.strip(), name
        assert all(line.startswith(f"{p}: ") for line in err.strip().splitlines()), err
    err_lines = None
    code = main(["check-config", "-c", str(tmp_path / "bad.yaml")])
    err_lines = capsys.readouterr().err.splitlines()
    assert any("vehicle.mass_kg" in ln for ln in err_lines)
    assert any("signals.speed.RR.signal" in ln for ln in err_lines)
    assert code == 2
    code = main(["check-config", "-c", str(tmp_path / "missing.yaml")])
    assert code == 2 and "Traceback" not in capsys.readouterr().err
