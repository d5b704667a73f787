"""What each analysis writes, and when deflation runs by default: shared by the pipeline and the
CLI. No imports, so that ``slitcont run --help`` and the CLI's input checks stay fast."""

#: Deflation's mode search is on by default only for models with at most this many unilateral
#: coordinates (above, it takes minutes).
AUTO_DEFLATION_LIMIT = 4

#: The files each analysis writes (name, what it holds); the full analysis's last one only with
#: ``--panels``.
OUTPUTS = {
    "full": (
        ("bifurcation.json", "the bifurcation graph: special points, branch segments, states "
                             "(schema slitcont/schemas/bifurcation-graph.schema.json)"),
        ("diagram.png", "the bifurcation diagram x_m(eps): stable solid, unstable dashed, events marked"),
        ("transitions.json", "the hysteron transition graph: stable states and the transitions "
                             "between them (schema slitcont/schemas/transition-graph.schema.json)"),
        ("transitions.png", "the transition graph drawn over the diagram"),
        ("diagram_panels.png", "with --panels only: closed, free and combined solutions (the "
                               "paper's Fig. 3 B-D)"),
    ),
    "protocol": (
        ("transitions.json", "the transition graph restricted to what the protocol visits "
                             "(method.analysis = protocol, method.restricted = true)"),
        ("transitions.png", "the visited states and transitions"),
        ("protocol.json", "the curves x_m(eps) a slow compression and decompression records, and the "
                          "transitions taken, per buckling branch"),
        ("protocol.png", "those curves"),
    ),
}
