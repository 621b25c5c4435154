from capsulekit.cli import app

app(prog_name="capsulekit")
