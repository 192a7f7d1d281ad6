"""`python -m s2v ...`: the same CLI as the `s2v` console script."""

from ._cli import main

main()
