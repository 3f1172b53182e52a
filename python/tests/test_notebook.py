"""examples/python/partial_gae.ipynb runs top to bottom (nbclient, the installed wheel)."""

import pathlib

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")

NB = pathlib.Path(__file__).resolve().parents[2] / "examples" / "python" / "partial_gae.ipynb"


def test_the_notebook_runs(tmp_path):
    nb = nbformat.read(NB, as_version=4)
    nbclient.NotebookClient(nb, timeout=300, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}).execute()
    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])]
    assert not [o for o in outputs if o.get("output_type") == "error"]
    text = "".join(o.get("text", "") for o in outputs if o.get("output_type") == "stream")
    assert "used steps:" in text and "mean |B_t|" in text
    # the three figures (the windows' advantages, B_t by position, the used/carried steps), as Jupyter shows them (written out for a look: PGAE_NOTEBOOK_PNGS)
    pngs = [o["data"]["image/png"] for o in outputs if "image/png" in o.get("data", {})]
    assert len(pngs) == 3, len(pngs)
    import base64, os
    if os.environ.get("PGAE_NOTEBOOK_PNGS"):
        d = pathlib.Path(os.environ["PGAE_NOTEBOOK_PNGS"])
        d.mkdir(parents=True, exist_ok=True)
        for i, p in enumerate(pngs):
            (d / f"figure{i + 1}.png").write_bytes(base64.b64decode(p))
