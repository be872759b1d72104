"""The paper's experiments on the bundled protocols: reconstruction (Figs. 3-4) and tracking
(Table 3, Figs. 6-7). Their command-line options live in ``gpdmgraph.cli.experiment``."""
