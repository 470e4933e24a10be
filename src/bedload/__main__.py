from bedload.cli import run

run()
