"""``python -m trirotor``: the ``trirotor`` command."""

from trirotor.cli import app

app(prog_name="trirotor")
