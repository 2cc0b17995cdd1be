"""`groundstation paper`: the paper's evaluation regenerated, one module per figure group.

Each module draws its figures into the output folder and returns the `Claim`s it measured
(groundstation.paper.claims); `report` writes them as one markdown table beside the figures.
"""
