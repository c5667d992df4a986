"""Every bad input is one clear line: exit status 2 (CLI) or the documented exception (API), the
message names the field and the rule, no traceback, nothing written.

Each CLI case runs `flatbeam` in-process in an empty folder (plus its config file, if any); the
folder must hold nothing new afterwards. A handful run as real processes too.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from flatbeam.common.errors import BeamError, FlatbeamError, InputError, PlanError
from flatbeam.integration.cli import MAX_MESH_INTERVALS, main

ROOT = Path(__file__).resolve().parents[1]

#: one [[beam.segment]] with rho = EI = 1 and the given length/end line(s)
SEG = '[[beam.segment]]\n{}\nrho = "1"\nEI = "1"\n'

# (id, argv, config text or None, words the one line must contain)
# CONFIG in argv is replaced by the config file's path; a leading "@" in a word means "case-insensitive".
CLI_CASES = [
    # beam values
    ("L zero", ["plan", "--config", "CONFIG"], "[beam]\nL = 0\n", ["beam.L", "[0.001, 100] m"]),
    ("L negative", ["plan", "--config", "CONFIG"], "[beam]\nL = -1\n", ["beam.L", "[0.001, 100] m"]),
    ("L word", ["plan", "--config", "CONFIG"], '[beam]\nL = "abc"\n', ["beam.L", "unknown name 'abc'"]),
    ("L inf", ["plan", "--config", "CONFIG"], "[beam]\nL = inf\n", ["beam.L", "finite"]),
    ("L nan", ["plan", "--config", "CONFIG"], "[beam]\nL = nan\n", ["beam.L", "finite"]),
    ("L bool", ["plan", "--config", "CONFIG"], "[beam]\nL = true\n", ["beam.L", "number"]),
    ("m negative", ["plan", "--config", "CONFIG"], "[beam]\nm = -0.1\n", ["beam.m", "[0, 10000] kg"]),
    ("J negative", ["plan", "--config", "CONFIG"], "[beam]\nJ = -1e-4\n", ["beam.J", "[0, 1000] kg m^2"]),
    ("m with x", ["plan", "--config", "CONFIG"], '[beam]\nm = "x"\n', ["beam.m", "must be a number"]),
    ("rho nan", ["plan", "--config", "CONFIG"], '[beam]\nrho = "nan"\n', ["beam.rho", "unknown name 'nan'"]),
    ("rho negative", ["plan", "--config", "CONFIG"], '[beam]\nrho = "-1"\n', ["beam.rho", "strictly positive"]),
    ("EI zero", ["plan", "--config", "CONFIG"], '[beam]\nEI = "0"\n', ["beam.EI", "strictly positive"]),
    ("EI root", ["plan", "--config", "CONFIG"], '[beam]\nEI = "x - 0.1"\n', ["beam.EI", "strictly positive"]),
    ("EI pole", ["plan", "--config", "CONFIG"], '[beam]\nEI = "1/(x - 0.25)"\n', ["beam.EI", "finite"]),
    ("rho log", ["plan", "--config", "CONFIG"], '[beam]\nrho = "log(x)"\n', ["beam.rho", "finite"]),
    ("rho Abs", ["plan", "--config", "CONFIG"], '[beam]\nrho = "Abs(x-0.25)+0.1"\n', ["beam.rho", "analytic"]),
    ("rho list", ["plan", "--config", "CONFIG"], "[beam]\nrho = [1, 2]\n", ["beam.rho", "must be"]),
    ("rho bool", ["plan", "--config", "CONFIG"], "[beam]\nrho = true\n", ["beam.rho", "must be"]),
    ("rho other symbol", ["plan", "--config", "CONFIG"], '[beam]\nrho = "1 + y"\n', ["beam.rho", "unknown name 'y'"]),
    ("rho caret", ["plan", "--config", "CONFIG"], '[beam]\nrho = "1 + x^2"\n', ["beam.rho", "**"]),
    ("rho huge power", ["plan", "--config", "CONFIG"], '[beam]\nrho = "9**9**9"\n', ["beam.rho", "bits"]),
    ("EI code", ["plan", "--config", "CONFIG"], '[beam]\nEI = "__import__(\\"sys\\").exit(7)"\n', ["beam.EI"]),
    # config shape
    ("beam unknown key", ["plan", "--config", "CONFIG"], "[beam]\ntip_mass = 1\n",
     ["tip_mass", "allowed: L, m, J, rho, EI"]),
    ("transfer unknown key", ["plan", "--config", "CONFIG"], "[transfer]\nTT = 3\n", ["TT", "allowed: T, s, N"]),
    ("table beams", ["plan", "--config", "CONFIG"], "[beams]\nL = 1\n", ["[beams]", "allowed tables: [beam]"]),
    ("table transfers", ["plan", "--config", "CONFIG"], "[transfers]\nT = 1\n", ["[transfers]", "[transfer]"]),
    ("key outside tables", ["plan", "--config", "CONFIG"], "T = 3\n[transfer]\ns = 1.5\n",
     ["'T'", "outside any table"]),
    ("beam not a table", ["plan", "--config", "CONFIG"], "beam = 3\n", ["'beam'", "outside any table"]),
    ("beam sub-table", ["plan", "--config", "CONFIG"], "[beam.extra]\nL = 1\n", ["extra", "allowed: L"]),
    ("invalid TOML", ["plan", "--config", "CONFIG"], "[beam\nL = 1\n", ["not valid TOML"]),
    ("coefficients shape", ["coefficients", "--config", "CONFIG"], "[beams]\n", ["[beams]", "allowed tables"]),
    ("missing config", ["plan", "--config", "no-such.toml"], None, ["no-such.toml", "does not exist"]),
    ("config is a folder", ["plan", "--config", "."], None, ["is a folder"]),
    # transfer values
    ("T zero", ["plan", "--config", "CONFIG"], "[transfer]\nT = 0\n", ["transfer.T", "> 0"]),
    ("T negative", ["plan", "--config", "CONFIG"], "[transfer]\nT = -1\n", ["transfer.T", "> 0"]),
    ("T string", ["plan", "--config", "CONFIG"], '[transfer]\nT = "3"\n', ["transfer.T", "finite number"]),
    ("T nan", ["plan", "--config", "CONFIG"], "[transfer]\nT = nan\n", ["transfer.T", "finite"]),
    ("s one", ["plan", "--config", "CONFIG"], "[transfer]\ns = 1\n", ["transfer.s", "(1, 2)"]),
    ("s two", ["plan", "--config", "CONFIG"], "[transfer]\ns = 2\n", ["transfer.s", "(1, 2)"]),
    ("s big", ["plan", "--config", "CONFIG"], "[transfer]\ns = 2.5\n", ["transfer.s", "(1, 2)"]),
    ("N negative", ["plan", "--config", "CONFIG"], "[transfer]\nN = -1\n", ["transfer.N", "[0, 200]"]),
    ("N too many", ["plan", "--config", "CONFIG"], "[transfer]\nN = 201\n", ["transfer.N", "[0, 200]"]),
    ("N fraction", ["plan", "--config", "CONFIG"], "[transfer]\nN = 2.5\n", ["transfer.N", "whole number"]),
    ("N word", ["plan", "--config", "CONFIG"], '[transfer]\nN = "many"\n', ["transfer.N", "auto"]),
    ("N bool", ["plan", "--config", "CONFIG"], "[transfer]\nN = true\n", ["transfer.N", "whole number"]),
    ("N zero diverges", ["plan", "--config", "CONFIG"], "[transfer]\nN = 0\n", ["transfer.N = 0", "converged"]),
    ("tol zero", ["plan", "--config", "CONFIG"], "[transfer]\ntol = 0\n", ["transfer.tol", "(0, 1)"]),
    ("tol one", ["plan", "--config", "CONFIG"], "[transfer]\ntol = 1\n", ["transfer.tol", "(0, 1)"]),
    ("start syntax", ["plan", "--config", "CONFIG"], '[transfer]\nstart = "t +"\n', ["transfer.start", "not a valid"]),
    ("start not linear", ["plan", "--config", "CONFIG"], '[transfer]\nstart = "exp(t**2)"\n',
     ["transfer.start", "not linear"]),
    ("start log", ["plan", "--config", "CONFIG"], '[transfer]\nstart = "log(1+t)"\n', ["transfer.start", "form"]),
    ("start Heaviside", ["plan", "--config", "CONFIG"], '[transfer]\nstart = "Heaviside(t-1)"\n',
     ["transfer.start", "analytic in t"]),
    ("end other symbol", ["plan", "--config", "CONFIG"], '[transfer]\nend = "x"\n', ["transfer.end", "'x'"]),
    ("end list", ["plan", "--config", "CONFIG"], "[transfer]\nend = [0]\n", ["transfer.end", "must be"]),
    ("auto diverges", ["plan", "--config", "CONFIG"], '[transfer]\nT = 0.05\ns = 1.9\nN = "auto"\n',
     ["does not converge", "longer T"]),
    # paths
    ("csv missing folder", ["plan", "--csv", "no/such/dir/x.csv"], None, ["--csv", "does not exist"]),
    ("csv under a file", ["plan", "--csv", "afile/x.csv"], None, ["--csv", "is a file, not a folder"]),
    ("csv in /proc", ["plan", "--csv", "/proc/x.csv"], None, ["--csv", "cannot write"]),
    ("csv is a folder", ["plan", "--csv", "."], None, ["--csv", "is a folder"]),
    ("plot missing folder", ["plan", "--plot", "nodir/p.png"], None, ["--plot", "does not exist"]),
    ("planner fmu in /proc", ["export", "planner-fmu", "/proc/x.fmu"], None, ["OUT", "cannot write"]),
    ("plant fmu missing folder", ["export", "plant-fmu", "nodir/x.fmu"], None, ["OUT", "does not exist"]),
    ("ssp under a file", ["export", "system", "afile/x.ssp"], None, ["OUT", "is a file"]),
    ("modelica in /proc", ["export", "modelica", "/proc/x.mo"], None, ["OUT", "cannot write"]),
    ("reproduce onto a file", ["reproduce", "--out", "afile"], None, ["--out", "is a file"]),
    ("reproduce missing parent", ["reproduce", "--out", "no/such/out"], None, ["--out", "does not exist"]),
    # flags and numbers on the command line
    ("dt zero", ["plan", "--dt", "0"], None, ["--dt", "> 0"]),
    ("dt nan", ["plan", "--dt", "nan"], None, ["--dt", "finite"]),
    ("dt tiny", ["plan", "--dt", "1e-9"], None, ["--dt", "steps"]),
    ("dt word", ["plan", "--dt", "abc"], None, ["--dt", "invalid float"]),
    ("problem 3", ["plan", "--problem", "3"], None, ["--problem", "invalid choice"]),
    ("problem and config", ["plan", "--problem", "1", "--config", "x.toml"], None, ["not allowed with"]),
    ("unknown flag", ["plan", "--bogus"], None, ["unrecognized arguments: --bogus"]),
    ("planner -n", ["export", "planner-fmu", "x.fmu", "-n", "20"], None, ["unrecognized arguments: -n"]),
    ("plant --problem", ["export", "plant-fmu", "x.fmu", "--problem", "1"], None,
     ["unrecognized arguments: --problem"]),
    ("system fmi 4", ["export", "system", "x.ssp", "--fmi", "4"], None, ["--fmi", "invalid choice"]),
    ("plant fmi 1", ["export", "plant-fmu", "x.fmu", "--fmi", "1"], None, ["--fmi", "invalid choice"]),
    ("unknown kind", ["export", "fmu", "x.fmu"], None, ["invalid choice: 'fmu'"]),
    ("no kind", ["export"], None, ["KIND"]),
    ("modal kind", ["export", "plant-fmu", "x.fmu", "--model-exchange", "bogus"], None,
     ["--model-exchange", "invalid choice"]),
    ("modal modes alone", ["export", "plant-fmu", "x.fmu", "--me-modes", "4"], None,
     ["--me-modes = 4", "--model-exchange modal"]),
    ("modal modes zero", ["export", "plant-fmu", "x.fmu", "--model-exchange", "modal", "--me-modes", "0"], None,
     ["--me-modes = 0", "[1, 150]"]),
    ("modal modes above mesh", ["export", "plant-fmu", "x.fmu", "-n", "20", "--model-exchange", "modal",
                                "--me-modes", "21"], None, ["--me-modes = 21", "[1, 20]"]),
    ("modal fmi 3", ["export", "plant-fmu", "x.fmu", "--model-exchange", "modal", "--fmi", "3"], None,
     ["--model-exchange modal", "--fmi 2"]),
    ("mesh huge", ["export", "plant-fmu", "x.fmu", "-n", "100000"], None, ["-n = 100000", str(MAX_MESH_INTERVALS)]),
    ("mesh zero", ["export", "plant-fmu", "x.fmu", "-n", "0"], None, ["-n = 0", "intervals"]),
    ("mesh three", ["export", "system", "x.ssp", "-n", "3"], None, ["-n = 3", "intervals"]),
    ("mesh modelica", ["export", "modelica", "x.mo", "-n", "1"], None, ["-n = 1", "intervals"]),
    ("mesh word", ["export", "plant-fmu", "x.fmu", "-n", "many"], None, ["-n", "invalid int"]),
    ("coefficients N negative", ["coefficients", "-N", "-1"], None, ["N = -1", "[0, 200]"]),
    ("coefficients N big", ["coefficients", "-N", "201"], None, ["N = 201", "[0, 200]"]),
    ("coefficients digits 0", ["coefficients", "--digits", "0"], None, ["digits = 0", "[1, 1000]"]),
    ("coefficients digits big", ["coefficients", "--digits", "1001"], None, ["digits = 1001", "[1, 1000]"]),
    ("coefficients latex k", ["coefficients", "-N", "3", "--latex", "4"], None, ["k = 4", "[0, 3]"]),
    ("no command", [], None, ["COMMAND"]),
    # issue 26: physical ranges, checked before any work (common.checks.RANGES)
    ("L 1e400", ["plan", "--config", "CONFIG"], '[beam]\nL = "1e400"\n', ["beam.L = '1e400'", "[0.001, 100] m"]),
    ("L 1e-300", ["plan", "--config", "CONFIG"], "[beam]\nL = 1e-300\n", ["beam.L = 1e-300", "[0.001, 100] m"]),
    ("L 1 km", ["plan", "--config", "CONFIG"], "[beam]\nL = 1000\n", ["beam.L = 1000", "[0.001, 100] m"]),
    ("L irrational", ["plan", "--config", "CONFIG"], '[beam]\nL = "2*pi/10"\n', ["beam.L", "rational"]),
    ("m 1e300", ["plan", "--config", "CONFIG"], "[beam]\nm = 1e300\n", ["beam.m = 1e+300", "[0, 10000] kg"]),
    ("m 1e400 string", ["plan", "--config", "CONFIG"], '[beam]\nm = "1e400"\n', ["beam.m = '1e400'", "[0, 10000] kg"]),
    ("J 1e9", ["plan", "--config", "CONFIG"], "[beam]\nJ = 1e9\n", ["beam.J = 1000000000.0", "[0, 1000] kg m^2"]),
    ("EI 1e400", ["plan", "--config", "CONFIG"], '[beam]\nEI = "1e400"\n',
     ["beam.EI = '1e400'", "[1e-06, 1e+10] N m^2"]),
    ("EI 1e11", ["plan", "--config", "CONFIG"], "[beam]\nEI = 1e11\n", ["beam.EI", "[1e-06, 1e+10] N m^2"]),
    ("EI tiny", ["plan", "--config", "CONFIG"], '[beam]\nEI = "1e-9*(1+x)"\n', ["beam.EI", "[1e-06, 1e+10] N m^2"]),
    ("rho 1e400", ["plan", "--config", "CONFIG"], '[beam]\nrho = "1e400"\n', ["beam.rho = '1e400'", "kg/m"]),
    ("rho 1e400 slope", ["plan", "--config", "CONFIG"], '[beam]\nrho = "1 + 1e400*x"\n', ["beam.rho", "float64"]),
    ("rho heavy", ["plan", "--config", "CONFIG"], '[beam]\nrho = "1e6"\n', ["beam.rho", "[1e-06, 100000] kg/m"]),
    ("EI pole inside", ["plan", "--config", "CONFIG"], '[beam]\nEI = "1/(x-0.2501)**2"\n',
     ["beam.EI = '1/(x-0.2501)**2'", "pole at x = 0.2501"]),
    ("rho pole inside", ["plan", "--config", "CONFIG"], '[beam]\nrho = "2 + 1/(3*x-1)**2"\n',
     ["beam.rho", "pole at x = 0.3333"]),
    ("stiff 1 mm beam", ["export", "plant-fmu", "x.fmu", "--config", "CONFIG"],
     '[beam]\nL = 0.001\nrho = "1e-6"\nEI = "1e10"\n', ["beam.sqrt(EI/(rho L^4)) = 1e+14", "[0.001, 1e+06] rad/s"]),
    ("limp 100 m beam", ["plan", "--config", "CONFIG"], '[beam]\nL = 100\nrho = "1e5"\nEI = "1e-6"\n',
     ["beam.sqrt(EI/(rho L^4))", "rad/s"]),
    ("T 1e308", ["plan", "--config", "CONFIG"], "[transfer]\nT = 1e308\n", ["transfer.T = 1e+308", "[0.01, 1000] s"]),
    ("T 1e-9", ["plan", "--config", "CONFIG"], "[transfer]\nT = 1e-9\n", ["transfer.T = 1e-09", "[0.01, 1000] s"]),
    ("T inf", ["plan", "--config", "CONFIG"], "[transfer]\nT = inf\n", ["transfer.T", "finite"]),
    ("T short default dt", ["plan", "--config", "CONFIG"], "[transfer]\nT = 0.01\ns = 1.9\n",
     ["transfer.N = 20", "T = 0.01", "longer T"]),
    ("start 1e300", ["plan", "--config", "CONFIG"], "[transfer]\nstart = 1e300\n",
     ["transfer.start", "[-1000, 1000] m"]),
    ("end 2 km", ["plan", "--config", "CONFIG"], '[transfer]\nend = "2000"\n', ["transfer.end = '2000'", "1000] m"]),
    ("start grows", ["plan", "--config", "CONFIG"], '[transfer]\nstart = "exp(10*t)"\n',
     ["transfer.start", "[-1000, 1000] m"]),
    ("start 1e400", ["plan", "--config", "CONFIG"], '[transfer]\nstart = "1e400"\n', ["transfer.start", "finite"]),
    ("start degree 300", ["plan", "--config", "CONFIG"], '[transfer]\nstart = "(1+t)**100*(1+t)**100*(1+t)**100"\n',
     ["transfer.start", "at most 2000"]),
    ("start many terms", ["plan", "--config", "CONFIG"], '[transfer]\nstart = "(1+t+exp(-t))**60"\n',
     ["transfer.start", "at most 2000"]),
    ("export T 1e308", ["export", "planner-fmu", "x.fmu", "--config", "CONFIG"], "[transfer]\nT = 1e308\n",
     ["transfer.T", "[0.01, 1000] s"]),
    ("plant EI 1e400", ["export", "plant-fmu", "x.fmu", "--config", "CONFIG"], '[beam]\nEI = "1e400"\n', ["beam.EI"]),
    ("coefficients rho 1e400", ["coefficients", "--config", "CONFIG"], '[beam]\nrho = "1e400"\n', ["beam.rho"]),
    # config files that are no configs
    ("config BOM", ["plan", "--config", "CONFIG"], "\ufeff[transfer]\nT = 3\n", ["byte-order mark", "without BOM"]),
    ("config /dev/zero", ["plan", "--config", "/dev/zero"], None, ["/dev/zero", "not a regular file"]),
    ("config huge", ["plan", "--config", "CONFIG"], "# " + "x" * (1 << 20) + "\n", ["larger than 1024 KiB"]),
    ("config not UTF-8", ["plan", "--config", "CONFIG"], "[beam]\n# \udcff\n", ["not UTF-8"]),
    # an output that is an input (or another output): refused before anything runs, nothing overwritten
    ("csv over config", ["plan", "--config", "CONFIG", "--csv", "CONFIG"], "[transfer]\nT = 3\n",
     ["--csv", "--config file this command reads"]),
    ("plot over config", ["plan", "--config", "CONFIG", "--plot", "CONFIG"], "[transfer]\nT = 3\n",
     ["--plot", "--config"]),
    ("csv is plot", ["plan", "--csv", "a.out", "--plot", "a.out"], None, ["--plot = 'a.out'", "--csv output"]),
    ("csv over config spelled", ["plan", "--config", "CONFIG", "--csv", "sub/../c.toml"], "[transfer]\n",
     ["--csv", "--config"]),
    ("write-transfer over config", ["plan", "--config", "CONFIG", "--fastest", "--write-transfer", "CONFIG"],
     "[transfer]\n", ["--write-transfer", "--config"]),
    ("fmu over config", ["export", "planner-fmu", "CONFIG", "--config", "CONFIG"], "[transfer]\n", ["OUT", "--config"]),
    ("plant fmu over config", ["export", "plant-fmu", "CONFIG", "--config", "CONFIG"], "[beam]\n", ["OUT", "--config"]),
    ("ssp over config", ["export", "system", "CONFIG", "--config", "CONFIG"], "[transfer]\n", ["OUT", "--config"]),
    ("modelica over config", ["export", "modelica", "CONFIG", "--config", "CONFIG"], "[beam]\n", ["OUT", "--config"]),
    ("sweep out is study", ["sweep", "CONFIG", "--out", "CONFIG"], "[sweep.transfer]\nT = [2.0, 3.0]\n",
     ["--out", "STUDY"]),
    ("cross-check in /proc", ["export", "planner-fmu", "out.fmu", "--cross-check", "/proc/x"], None,
     ["--cross-check = '/proc/x'", "cannot write"]),
    ("cross-check is a file", ["export", "plant-fmu", "out.fmu", "--cross-check", "afile"], None,
     ["--cross-check = 'afile'", "is a file"]),
    ("cross-check no parent", ["export", "system", "out.ssp", "--cross-check", "no/such/dir"], None,
     ["--cross-check", "does not exist"]),
    ("reproduce in /proc", ["reproduce", "--out", "/proc/flatbeam-out"], None, ["--out", "cannot write"]),
    # the sweep command
    ("sweep scheduler scheme", ["sweep", "s.toml", "--scheduler", "nonsense://x"], None,
     ["--scheduler = 'nonsense://x'", "tcp"]),
    ("sweep scheduler empty host", ["sweep", "s.toml", "--scheduler", "tcp://"], None, ["--scheduler", "SCHEME://HOST"]),
    ("sweep empty robust", ["sweep", "CONFIG"], "[sweep.transfer]\nT = [2.0, 3.0]\n[robust]\n",
     ["robust", "remove the [robust] table"]),
    ("sweep T 1e308", ["sweep", "CONFIG"], "[transfer]\nT = 1e308\n[sweep.transfer]\ns = [1.4, 1.5]\n",
     ["transfer.T", "[0.01, 1000] s"]),
    # issue 25: segmented beams, attachments, profile tables (the CSV cases are CSV_CASES below)
    ("segments overlap", ["plan", "--config", "CONFIG"],
     SEG.format("end = 0.3") + SEG.format("end = 0.2") + SEG.format("end = 0.5"),
     ["beam.segment[2].end = 0.2", "must be > 0.3", "overlap"]),
    ("segment missing", ["plan", "--config", "CONFIG"], "[beam]\nL = 0.5\n" + SEG.format("length = 0.25")
     + SEG.format("length = 0.2"), ["beam.segment[2].end = 0.45", "cover [0, L] = [0, 0.5]", "missing from 0.45"]),
    ("segments too long", ["plan", "--config", "CONFIG"], "[beam]\nL = 0.5\n" + SEG.format("length = 0.3")
     + SEG.format("length = 0.3"), ["beam.segment[2].end = 0.6", "beyond the clamp", "beam.L = 0.5"]),
    ("segment zero length", ["plan", "--config", "CONFIG"], SEG.format("length = 0") + SEG.format("length = 0.5"),
     ["beam.segment[1].length = 0", "must be > 0", "zero length"]),
    ("segment no length", ["plan", "--config", "CONFIG"], SEG.format(""), ["beam.segment[1]", "length and end"]),
    ("segment both lengths", ["plan", "--config", "CONFIG"], SEG.format("length = 0.5\nend = 0.5"),
     ["beam.segment[1]", "exactly one of length and end"]),
    ("segment no EI", ["plan", "--config", "CONFIG"], '[[beam.segment]]\nlength = 0.5\nrho = "1"\n',
     ["beam.segment[1]", "missing key 'EI'"]),
    ("segment unknown key", ["plan", "--config", "CONFIG"], SEG.format("length = 0.5\nlenght = 1"),
     ["beam.segment[1]", "unknown key(s) lenght", "allowed: length, end, rho, EI"]),
    ("segment EI negative", ["plan", "--config", "CONFIG"],
     SEG.format("length = 0.25") + '[[beam.segment]]\nlength = 0.25\nrho = "1"\nEI = "0.3 - x"\n',
     ["beam.segment[2].EI = '0.3 - x'", "strictly positive on [0.25, 0.5]"]),
    ("segment rho Abs", ["plan", "--config", "CONFIG"], '[[beam.segment]]\nlength = 0.5\nrho = "Abs(x)"\nEI = "1"\n',
     ["beam.segment[1].rho", "analytic"]),
    ("segment not array", ["plan", "--config", "CONFIG"], '[beam.segment]\nlength = 0.5\nrho = "1"\nEI = "1"\n',
     ["beam.segment", "[[beam.segment]]"]),
    ("segments and rho", ["plan", "--config", "CONFIG"], '[beam]\nrho = "1"\n' + SEG.format("length = 0.5"),
     ["beam.rho", "beam.segment", "not both"]),
    ("mass at tip", ["plan", "--config", "CONFIG"], "[[beam.mass]]\nat = 0\nm = 0.1\n",
     ["beam.mass[1].at = 0", "(0, L) = (0, 0.5)", "tip mass is beam.m"]),
    ("mass beyond clamp", ["plan", "--config", "CONFIG"], "[[beam.mass]]\nat = 0.7\nm = 0.1\n",
     ["beam.mass[1].at = 0.7", "must be inside the beam"]),
    ("mass negative", ["plan", "--config", "CONFIG"], "[[beam.mass]]\nat = 0.2\nm = -0.1\n",
     ["beam.mass[1].m = -0.1", "[0, 10000] kg"]),
    ("mass no at", ["plan", "--config", "CONFIG"], "[[beam.mass]]\nm = 0.1\n", ["beam.mass[1]", "missing key 'at'"]),
    ("mass unknown key", ["plan", "--config", "CONFIG"], "[[beam.mass]]\nat = 0.2\nmass = 0.1\n",
     ["beam.mass[1]", "unknown key(s) mass", "allowed: at, m, J"]),
    ("table missing", ["plan", "--config", "CONFIG"], '[beam]\ntable = "none.csv"\n',
     ["beam.table = 'none.csv'", "does not exist"]),
    ("table and rho", ["plan", "--config", "CONFIG"], '[beam]\ntable = "p.csv"\nrho = "1"\n',
     ["beam.table = 'p.csv'", "give no rho, EI"]),
    # a schedule of moves baked into the planner FMU ([[moves]], fmu_planner.moves.parse_moves)
    ("moves no to", ["export", "planner-fmu", "x.fmu", "--config", "CONFIG"],
     "[limits]\nvelocity = 1\n[[moves]]\nat = 1.0\n", ["moves[1].to: missing"]),
    ("moves out of stroke", ["export", "planner-fmu", "x.fmu", "--config", "CONFIG"],
     "[limits]\nposition = [0, 0.4]\nvelocity = 1\n[[moves]]\nto = 0.6\n", ["moves[1].to = 0.6", "stroke [0.0, 0.4]"]),
    ("moves to word", ["export", "planner-fmu", "x.fmu", "--config", "CONFIG"],
     '[limits]\nvelocity = 1\n[[moves]]\nto = "x"\n', ["moves[1].to = 'x'", "finite number"]),
    ("moves at inf", ["export", "planner-fmu", "x.fmu", "--config", "CONFIG"],
     "[limits]\nvelocity = 1\n[[moves]]\nto = 0.1\nat = inf\n", ["moves[1].at = inf", "finite time"]),
    ("moves at decreasing", ["export", "planner-fmu", "x.fmu", "--config", "CONFIG"],
     "[limits]\nvelocity = 1\n[[moves]]\nto = 0.1\nat = 2\n[[moves]]\nto = 0.2\nat = 1\n",
     ["moves[2].at = 1.0", "before moves[1].at = 2.0"]),
    ("moves unknown key", ["export", "planner-fmu", "x.fmu", "--config", "CONFIG"],
     "[limits]\nvelocity = 1\n[[moves]]\nto = 0.1\nwhen = 2\n", ["unknown key(s) when", "allowed: to, at"]),
    ("moves as a table", ["export", "planner-fmu", "x.fmu", "--config", "CONFIG"],
     "[limits]\nvelocity = 1\n[moves]\nto = 0.1\n", ["moves = ", "array of tables"]),
    ("moves without limits", ["export", "planner-fmu", "x.fmu", "--config", "CONFIG"],
     "[[moves]]\nto = 0.1\n", ["[[moves]]", "needs the motion block", "[limits]"]),
]

# (id, CSV text, words): [beam] table = "p.csv" beside the config, for `plan --config`
CSV_CASES = [
    ("csv x decreasing", "x,rho,EI\n0,1,1\n0.3,1,1\n0.2,1,1\n0.5,1,1\n",
     ["beam.table = 'p.csv' line 4", "x = 0.2 after x = 0.3", "strictly increasing"]),
    ("csv x repeated", "0,1,1\n0.25,1,1\n0.25,2,2\n0.5,2,2\n", ["line 3", "strictly increasing"]),
    ("csv nan", "0,1,1\n0.5,nan,1\n", ["beam.table = 'p.csv' line 2", "rho = 'nan'", "not a finite decimal"]),
    ("csv one row", "x,rho,EI\n0,1,1\n", ["beam.table = 'p.csv'", "1 data row", "at least two rows"]),
    ("csv empty", "", ["beam.table = 'p.csv'", "0 data row", "at least two rows"]),
    ("csv two columns", "0,1\n0.5,1,1\n", ["line 1", "2 columns", "x, rho, EI"]),
    ("csv not at tip", "0.1,1,1\n0.5,1,1\n", ["line 1", "first x = 0.1", "x = 0"]),
    ("csv EI negative", "0,1,1\n0.5,1,-2\n", ["line 2", "EI = -2", "[1e-06, 1e+10] N m^2"]),
    ("csv L mismatch", "0,1,1\n0.4,1,1\n", ["beam.table = 'p.csv'", "last x = 0.4", "beam.L = 0.5"]),
]


@pytest.mark.parametrize("case", CSV_CASES, ids=[c[0] for c in CSV_CASES])
def test_cli_bad_profile_table(case, tmp_path, monkeypatch, capsys):
    _, text, words = case
    (tmp_path / "c.toml").write_text('[beam]\nL = 0.5\ntable = "p.csv"\n')
    (tmp_path / "p.csv").write_text(text)
    before = _snapshot(tmp_path)
    code, out, err = _run(["plan", "--config", str(tmp_path / "c.toml")], tmp_path, monkeypatch, capsys)
    assert code == 2, (code, out, err)
    lines = [ln for ln in err.strip().splitlines() if not _progress(ln)]
    assert len(lines) == 1 and "Traceback" not in err, err
    for w in words:
        assert w in lines[0], (w, lines[0])
    assert _snapshot(tmp_path) == before


def _progress(line: str) -> bool:
    """A progress line of a stage that took more than 2 s (printed before the error)."""
    return line.endswith(" ...") or " ... done in " in line


def _run(argv, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse's own errors
        code = exc.code
    out, err = capsys.readouterr()
    return code, out, err


def _snapshot(folder: Path) -> dict:
    """Every file and folder below ``folder`` (hidden ones too) with its bytes."""
    return {p.relative_to(folder): (p.read_bytes() if p.is_file() else None) for p in folder.rglob("*")}


def _write_config(path: Path, text: str) -> None:
    path.write_bytes(text.encode("utf-8", errors="surrogateescape"))  # \udcff: the byte 0xff


@pytest.mark.parametrize("case", CLI_CASES, ids=[c[0] for c in CLI_CASES])
def test_cli_bad_input(case, tmp_path, monkeypatch, capsys):
    _, argv, config, words = case
    (tmp_path / "afile").write_text("not a folder\n")
    (tmp_path / "out.fmu").write_bytes(b"an FMU from before\n")  # a failed export must leave it as it was
    if config is not None:
        _write_config(tmp_path / "c.toml", config)
    argv = [str(tmp_path / "c.toml") if a == "CONFIG" else a for a in argv]
    before = _snapshot(tmp_path)
    code, out, err = _run(argv, tmp_path, monkeypatch, capsys)
    assert code == 2, (code, out, err)
    lines = [ln for ln in err.strip().splitlines() if not _progress(ln)]
    assert len(lines) == 1, err
    assert "Traceback" not in err and "internal error" not in err and "Warning" not in err
    for w in words:
        if w.startswith("@"):
            assert w[1:].lower() in lines[0].lower(), (w, lines[0])
        else:
            assert w in lines[0], (w, lines[0])
    assert _snapshot(tmp_path) == before  # nothing written, nothing changed, no temporary file left


def test_failing_c_compiler_is_one_line(tmp_path, monkeypatch, capsys):
    fake = tmp_path / "bin"
    fake.mkdir()
    cc = fake / "cc"
    cc.write_text("#!/bin/sh\necho 'fatal error: the compiler is broken' >&2\nexit 1\n")
    cc.chmod(0o755)
    monkeypatch.setenv("PATH", f"{fake}{os.pathsep}{os.environ['PATH']}")
    monkeypatch.setenv("FLATBEAM_PLATFORMS", "host")  # the host's cc, found on PATH, not zig
    monkeypatch.setenv("FLATBEAM_BUILD_CACHE", str(tmp_path / "cache"))  # nothing cached: it must compile
    from flatbeam.fmukit import platforms

    monkeypatch.setattr(platforms, "zig_available", lambda: False)
    code, _, err = _run(["export", "planner-fmu", "p.fmu"], tmp_path, monkeypatch, capsys)
    assert code == 2
    lines = [ln for ln in err.strip().splitlines() if not _progress(ln)]
    assert len(lines) == 1 and "compiling" in lines[0] and "the compiler is broken" in lines[0]
    assert not (tmp_path / "p.fmu").exists()


def test_bad_progress_setting_is_one_line(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("FLATBEAM_PROGRESS_AFTER", "abc")
    code, out, err = _run(["plan", "--csv", "p.csv"], tmp_path, monkeypatch, capsys)
    assert code == 2 and out == ""
    assert err.strip() == ("flatbeam plan: error: FLATBEAM_PROGRESS_AFTER = 'abc': must be a number of seconds "
                           "in [0, 1e6]")
    assert list(tmp_path.iterdir()) == []


def test_an_overflow_warning_is_an_error_not_a_warning(tmp_path, monkeypatch, capsys):
    """An overflow that no range check caught ends the command in one line (exit 2), not a numpy
    RuntimeWarning beside a table of inf."""
    import numpy as np

    from flatbeam.integration import cli

    def overflowing(args, progress):
        print(np.float64(1e300) * np.float64(1e300))
        return 0

    monkeypatch.setattr(cli, "cmd_coefficients", overflowing)
    code, out, err = _run(["coefficients"], tmp_path, monkeypatch, capsys)
    assert code == 2 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "overflow encountered" in lines[0] and "nothing was written" in lines[0]


@pytest.mark.parametrize("failure, status", [(InputError("--cross-check: failed late"), 2),
                                             (KeyboardInterrupt(), 130)])
def test_failed_cross_check_leaves_the_old_fmu(failure, status, tmp_path, monkeypatch, capsys):
    """The FMU is built, then the cross-check fails (or Ctrl-C): OUT keeps its old bytes, and no
    hidden temporary file or folder stays behind."""
    from flatbeam.integration import crosscheck

    def failing(root, *args, **kwargs):
        (Path(root) / "half-written.csv").write_text("t,f\n")  # a partial artefact, then the failure
        raise failure

    monkeypatch.setattr(crosscheck, "for_export", failing)
    monkeypatch.setenv("FLATBEAM_PLATFORMS", "host")
    (tmp_path / "out.fmu").write_bytes(b"the FMU from before\n")
    (tmp_path / "cc").mkdir()
    (tmp_path / "cc" / "ReadMe.txt").write_text("artefacts from before\n")
    before = _snapshot(tmp_path)
    code, _, err = _run(["export", "planner-fmu", "out.fmu", "--cross-check", "cc"], tmp_path, monkeypatch, capsys)
    assert code == status, err
    assert _snapshot(tmp_path) == before


def test_interrupted_write_leaves_nothing(tmp_path):
    from flatbeam.common.files import atomic_write

    target = tmp_path / "a.csv"
    target.write_text("old\n")

    def interrupted(part):
        part.write_text("half")
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        atomic_write(target, interrupted)
    assert [p.name for p in tmp_path.iterdir()] == ["a.csv"] and target.read_text() == "old\n"


@pytest.mark.parametrize("argv, words", [
    (["plan", "--problem", "3"], "invalid choice"),
    (["export", "plant-fmu", "x.fmu", "-n", "100000"], "-n = 100000"),
    (["export", "planner-fmu", "/proc/x.fmu"], "cannot write"),
])
def test_real_process_exit_status(argv, words, tmp_path):
    proc = subprocess.run([sys.executable, "-m", "flatbeam", *argv], capture_output=True, text=True,
                          cwd=tmp_path, env={**os.environ, "PYTHONPATH": str(ROOT)}, timeout=120, check=False)
    assert proc.returncode == 2
    assert len(proc.stderr.strip().splitlines()) == 1 and words in proc.stderr
    assert list(tmp_path.iterdir()) == []


@pytest.mark.slow
def test_ctrl_c_leaves_no_temporary_file(tmp_path):
    """SIGINT to the process group (a terminal's Ctrl-C) in the middle of `reproduce` (FMU builds,
    figures in a second process): exit 130, an earlier run's file as it was, no hidden part file or
    staging folder anywhere below the working folder."""
    import signal
    import time

    out = tmp_path / "o"
    out.mkdir()
    (out / "figure2_inputs.png").write_bytes(b"an earlier run's figure")
    env = {**os.environ, "PYTHONPATH": str(ROOT), "FLATBEAM_PLATFORMS": "host"}
    proc = subprocess.Popen([sys.executable, "-m", "flatbeam", "reproduce", "--out", "o", "--no-compare"], cwd=tmp_path,
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    first = proc.stderr.readline()  # the first step is done: past the imports, in the run (not a timing)
    time.sleep(0.3)
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    err = first + err
    if proc.returncode == 0:
        pytest.skip("reproduce finished before the interrupt")
    assert proc.returncode == 130 and err.strip().splitlines()[-1].endswith("interrupted"), err
    assert [p.name for p in tmp_path.rglob("*")] == ["o", "figure2_inputs.png"]
    assert (out / "figure2_inputs.png").read_bytes() == b"an earlier run's figure"


# -- the Python API: the documented exception types -------------------------------------------
def _beam(**kw):
    from flatbeam.symbolic.beam import Beam

    return Beam(**kw)


def _transfer(**kw):
    from flatbeam.fmu_planner.planner import Transfer

    return Transfer(**kw)


def _gf(**kw):
    from flatbeam.symbolic.beam import Beam
    from flatbeam.symbolic.generating import generating_functions

    return generating_functions(Beam(), **kw)


def _plan(**kw):
    from flatbeam.fmu_planner.planner import Transfer, make_plan
    from flatbeam.symbolic.beam import Beam

    return make_plan(Beam(), Transfer(**kw))


def _config(tmp_path, text):
    from flatbeam.integration.config import load_config

    path = tmp_path / "c.toml"
    path.write_text(text)
    return load_config(path)


API_CASES = [
    ("Beam L=0", lambda tmp: _beam(L=0), BeamError, ["beam.L"]),
    ("Beam L=nan", lambda tmp: _beam(L=float("nan")), BeamError, ["beam.L", "finite"]),
    ("Beam rho nan", lambda tmp: _beam(rho="nan"), BeamError, ["beam.rho", "'nan'"]),
    ("Beam rho object", lambda tmp: _beam(rho=object()), BeamError, ["beam.rho"]),
    ("Beam rho sympy Abs", lambda tmp: _beam(rho=__import__("sympy").Abs(__import__("sympy").Symbol("x")) + 1),
     BeamError, ["beam.rho", "analytic"]),
    ("Beam EI callable raises", lambda tmp: _beam(EI=lambda x: 1 / 0), BeamError, ["beam.EI", "evaluated"]),
    ("Transfer T=-1", lambda tmp: _transfer(T=-1), PlanError, ["transfer.T"]),
    ("Transfer s=1", lambda tmp: _transfer(s=1), PlanError, ["transfer.s"]),
    ("Transfer N=-1", lambda tmp: _transfer(N=-1), PlanError, ["transfer.N"]),
    ("Transfer start code", lambda tmp: _transfer(start="open('x','w')"), PlanError, ["transfer.start"]),
    ("Transfer start object", lambda tmp: _transfer(start=[1]), PlanError, ["transfer.start"]),
    ("plan N=0", lambda tmp: _plan(N=0), PlanError, ["transfer.N = 0"]),
    ("gf N=-1", lambda tmp: _gf(N=-1), InputError, ["N = -1"]),
    ("gf digits=0", lambda tmp: _gf(digits=0), InputError, ["digits = 0"]),
    ("gf method", lambda tmp: _gf(method="magic"), InputError, ["method = 'magic'"]),
    ("config beams", lambda tmp: _config(tmp, "[beams]\n"), BeamError, ["[beams]"]),
    ("config outside", lambda tmp: _config(tmp, "x = 1\n"), BeamError, ["'x'", "outside any table"]),
    ("Beam m=1e300", lambda tmp: _beam(m=1e300), BeamError, ["beam.m = 1e+300", "[0, 10000] kg"]),
    ("Beam L=1e-300", lambda tmp: _beam(L=1e-300), BeamError, ["beam.L = 1e-300", "[0.001, 100] m"]),
    ("Beam L=10**400", lambda tmp: _beam(L=10**400), BeamError, ["beam.L", "[0.001, 100] m"]),
    ("Beam EI 1e400", lambda tmp: _beam(EI="1e400"), BeamError, ["beam.EI = '1e400'", "N m^2"]),
    ("Beam EI pole", lambda tmp: _beam(EI="1/(x-0.2501)**2"), BeamError, ["beam.EI", "pole at x = 0.2501"]),
    ("Beam rho callable huge", lambda tmp: _beam(rho=lambda x: 1e300 + 0 * x), BeamError, ["beam.rho", "kg/m"]),
    ("config T 1e308", lambda tmp: _config(tmp, "[transfer]\nT = 1e308\n"), PlanError,
     ["transfer.T", "[0.01, 1000] s"]),
    ("config BOM", lambda tmp: _config(tmp, "\ufeff[beam]\n"), BeamError, ["byte-order mark"]),
]


@pytest.mark.parametrize("case", API_CASES, ids=[c[0] for c in API_CASES])
def test_api_bad_input(case, tmp_path):
    _, call, kind, words = case
    with pytest.raises(kind) as info:
        call(tmp_path)
    assert isinstance(info.value, FlatbeamError)
    msg = str(info.value)
    assert "\n" not in msg
    for w in words:
        assert w in msg, (w, msg)


def test_at_least_sixty_cases():
    assert len(CLI_CASES) + len(API_CASES) >= 60


# issue 25: flatbeam modes and flatbeam calibrate (the plants' side)
STEP_CONFIG = "[beam]\nm = 0.402\nJ = 0\n" + SEG.format("length = 0.25") + SEG.format("length = 0.25")
AXIS_CLI_CASES = [
    ("modes count zero", ["modes", "--count", "0"], None, ["--count = 0", "1..10"]),
    ("modes mesh", ["modes", "-n", "2"], None, ["-n = 2", "4 to 2000"]),
    ("modes fine breakpoint", ["modes", "--config", "CONFIG"], "[[beam.mass]]\nat = 0.123457\nm = 0.1\n",
     ["beam breakpoint x = 0.123457", "more than 20000", "coarser grid"]),
    ("calibrate decreasing", ["calibrate", "--config", "CONFIG", "--frequencies", "0.8", "0.7", "--fit", "m"],
     STEP_CONFIG, ["--frequencies value 2 = 0.7", "above the one before"]),
    ("calibrate nan", ["calibrate", "--config", "CONFIG", "--frequencies", "nan", "--fit", "m"], STEP_CONFIG,
     ["--frequencies value 1 = nan", "finite number of Hz > 0"]),
    ("calibrate negative", ["calibrate", "--config", "CONFIG", "--frequencies", "-1", "--fit", "m"], STEP_CONFIG,
     ["--frequencies value 1 = -1.0", "> 0"]),
    ("calibrate no mass", ["calibrate", "--config", "CONFIG", "--frequencies", "1", "--fit", "mass1.m"], STEP_CONFIG,
     ["--fit mass1.m", "not a parameter of this beam", "no [[beam.mass]]"]),
    ("calibrate unknown", ["calibrate", "--config", "CONFIG", "--frequencies", "1", "--fit", "E"], STEP_CONFIG,
     ["--fit E", "allowed: m, J, EI_scale, rho_scale"]),
    ("calibrate twice", ["calibrate", "--config", "CONFIG", "--frequencies", "1", "--fit", "m", "m"], STEP_CONFIG,
     ["--fit = m m", "named twice"]),
    ("calibrate zero start", ["calibrate", "--config", "CONFIG", "--frequencies", "1", "--fit", "J"], STEP_CONFIG,
     ["--fit J", "0.0", "value > 0 to start from"]),
    ("calibrate over input", ["calibrate", "--config", "CONFIG", "--frequencies", "1", "--fit", "m", "--out",
                              "CONFIG"], STEP_CONFIG, ["--out", "the --config file"]),
]


@pytest.mark.parametrize("case", AXIS_CLI_CASES, ids=[c[0] for c in AXIS_CLI_CASES])
def test_cli_bad_input_modes_and_calibrate(case, tmp_path, monkeypatch, capsys):
    test_cli_bad_input(case, tmp_path, monkeypatch, capsys)
