"""`python -m cnnpath` runs the command-line interface."""

from cnnpath.flows.cli import main

main(prog_name="cnnpath")
