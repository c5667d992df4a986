"""`flatbeam coefficients`: table, JSON with the requested digits, LaTeX, clear errors."""

import json

import mpmath
from reference import c_from, rel_digits, taylor_reference

from flatbeam.integration.cli import main
from flatbeam.symbolic.beam import Beam


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_json_keys_and_digits(capsys):
    code, out, _ = run(capsys, "coefficients", "--json", "-N", "8", "--digits", "25")
    assert code == 0
    data = json.loads(out)
    for key in ("g_L", "dg_L", "h_L", "dh_L", "c", "method"):
        assert len(data[key]) == 9, key
    assert data["method"] == ["exact"] * 9
    mantissa = data["g_L"][5].split("e")[0].lstrip("-").replace(".", "")
    assert len(mantissa) == 25
    b = Beam.experiment()
    ref = taylor_reference(b.rho.expr, b.EI.expr, b.L, b.m, b.J, 8, dps=50)
    with mpmath.workdps(40):
        for l, (text, want) in enumerate(zip(data["c"], c_from(ref, 50))):
            assert rel_digits(mpmath.mpf(text), want) >= 24, l


def test_table_and_config(capsys, tmp_path):
    cfg = tmp_path / "beam.toml"
    cfg.write_text('[beam]\nL = 1\nm = 0\nJ = 0\nrho = "2"\nEI = "3"\n')
    code, out, _ = run(capsys, "coefficients", "--config", str(cfg), "-N", "3", "--digits", "12")
    assert code == 0
    assert "c_l (cart input)" in out and "L=1, m=0, J=0" in out
    assert "1.00000000000 " in out  # c_0 = 1 with the 12 digits asked for


def test_latex(capsys):
    code, out, _ = run(capsys, "coefficients", "--latex", "2", "-N", "3")
    assert code == 0
    assert out.startswith("g_{2} = ") and "h_{2} = " in out and "\\log" in out and "\\xi = 3 x + 1" in out


def test_errors_are_clear(capsys, tmp_path):
    code, _, err = run(capsys, "coefficients", "-N", "-3")
    assert code == 2 and "N = -3" in err
    code, _, err = run(capsys, "coefficients", "--config", str(tmp_path / "none.toml"))
    assert code == 2 and "does not exist" in err
    bad = tmp_path / "bad.toml"
    bad.write_text('[beam]\nEI = "1 - 4*x"\n')
    code, _, err = run(capsys, "coefficients", "--config", str(bad))
    assert code == 2 and "beam.EI" in err and "strictly positive" in err
    code, _, err = run(capsys, "coefficients", "--latex", "9", "-N", "3")
    assert code == 2 and "k = 9" in err
