"""Layer 4: gameplay graphs in YAML: model, diagnostics, guards, validation and the state machine.

    from engine.graph import load_graph, StateMachine
    machine = StateMachine(load_graph("graphs/locomotion.yaml"))
    result = machine.tick(1 / 60, {"stick": (0.0, 1.0), "gait": "run"})
    result.policy  # engine.search.policy.MatchPolicy of the active state
"""

from engine.graph.compile import CompiledGraph, load_graph
from engine.graph.machine import StateMachine, TickResult
from engine.graph.model import Graph
from engine.graph.validate import GraphReport, validate_graph, validate_graph_text

__all__ = ["CompiledGraph", "Graph", "GraphReport", "StateMachine", "TickResult", "load_graph", "validate_graph",
           "validate_graph_text"]
