"""Issue 26 (second field trial): the command lines' shared habits and what the README's
commands tripped over. Each item has a test here (the item's number is in the name)."""

import pathlib
import shutil

import numpy as np
import pytest

import hexlin
from hexlin.cli.bode import main as bode_main
from hexlin.errors import ModelError

ROOT = pathlib.Path(__file__).resolve().parents[1]
DATA = ROOT / "tests" / "data"


def _structure_without_outputs(folder):
    """A matrices structure file (the test panel's M and K) with no [structure.outputs]."""
    shutil.copy(DATA / "panel.npz", folder / "panel.npz")
    path = folder / "panel.toml"
    path.write_text('[structure]\nkind = "matrices"\nname = "bare panel"\nfile = "panel.npz"\n'
                    "modal_damping = 0.02\ninterface = [0, 1, 2, 3, 4, 5]\n")
    return path


@pytest.mark.parametrize("outputs", ["structure_acceleration", "structure_motion"])
def test_28_structure_signals_without_outputs_table_api(tmp_path, outputs):
    from hexlin.structure import couple, load_structure

    system = couple(hexlin.linearize(hexlin.preset("hexapod2")),
                    load_structure(_structure_without_outputs(tmp_path)))
    with pytest.raises(ModelError, match=r"\[structure\.outputs\]") as info:
        system.transfer_matrix([1.0, 10.0], outputs=outputs)
    assert outputs in str(info.value) and "\n" not in str(info.value)
    with pytest.raises(ModelError, match=r"\[structure\.outputs\]"):
        system.state_space(outputs=outputs)
    with pytest.raises(ModelError, match=r"\[structure\.outputs\]"):
        system.transfer_matrix([1.0], inputs="structure_force", outputs="base_wrench")
    assert system.transfer_matrix([1.0], outputs="base_wrench").H.shape == (1, 6, 6)


def test_28_structure_acceleration_without_outputs_table_cli(tmp_path, capsys):
    base = _structure_without_outputs(tmp_path)
    out = tmp_path / "out"
    status = bode_main(["hexapod2", "--base", str(base), "--outputs",
                        "structure_acceleration", "--points", "20", "--out", str(out)])
    err = capsys.readouterr().err
    assert status == 2
    assert err.count("\n") == 1 and "[structure.outputs]" in err, err
    assert err.startswith("hexlin.bode: error: outputs: structure_acceleration")
    assert not out.exists()
