from spsim.cli import app

app(prog_name="spsim")
