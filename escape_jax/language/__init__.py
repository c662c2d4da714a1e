"""Language understanding: instruction -> ALFRED parameters -> subgoals.

    from escape_jax.language import parse
    p = parse("Put a washed apple in the fridge.")   # goal only
    p.task_type, p.pddl_params, p.confidence, p.subgoals

Modules: tokenizer (vocabulary + typo correction), labels (fields, label spaces, constrained
decoding), parser (the flax model), train, bundle (files + jitted prediction), evaluate,
templates (subgoal expansion, agreement with expert plans), api (parse, cli_parse).
"""

from escape_jax.language.api import Parse, cli_parse, parse, parse_many
from escape_jax.language.bundle import ParserFileError, load, shipped
from escape_jax.language.evaluate import cli_evaluate, evaluate
from escape_jax.language.templates import Subgoal, expand, expand_params
from escape_jax.language.train import TrainConfig, train

__all__ = ["Parse", "ParserFileError", "Subgoal", "TrainConfig", "cli_evaluate", "cli_parse",
           "evaluate", "expand", "expand_params", "load", "parse", "parse_many", "shipped",
           "train"]
