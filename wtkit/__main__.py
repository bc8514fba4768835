from wtkit.cli import app

app(prog_name="wtkit")
