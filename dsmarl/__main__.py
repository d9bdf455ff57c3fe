from dsmarl.cli import app

app(prog_name="dsmarl")
