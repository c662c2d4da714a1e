"""Language understanding: instruction -> ALFRED parameters -> subgoals.

    from escape_jax.language import parse
    p = parse("Put a washed apple in the fridge.")   # goal only
    p.task_type, p.pddl_params, p.confidence, p.subgoals

Modules: tokenizer (vocabulary + typo correction), labels (fields, label spaces, constrained
decoding), parser (the flax model), train, bundle (files + jitted prediction), evaluate,
templates (subgoal expansion, agreement with expert plans), api (parse, cli_parse).

The names below are imported on first use (PEP 562), so that `escape parse` does not import
training and evaluation (optax and more). `train` and `evaluate` name functions here only
until their submodules are imported; import them from `escape_jax.language.train` and
`escape_jax.language.evaluate` to be sure.
"""

import importlib

_EXPORTS = {
    "Parse": "api", "cli_parse": "api", "parse": "api", "parse_many": "api",
    "ParserFileError": "bundle", "load": "bundle", "shipped": "bundle",
    "cli_evaluate": "evaluate", "evaluate": "evaluate",
    "Subgoal": "templates", "expand": "templates", "expand_params": "templates",
    "TrainConfig": "train", "train": "train",
}
__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    if name not in _EXPORTS:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    module = importlib.import_module(f"{__name__}.{_EXPORTS[name]}")
    for n, m in _EXPORTS.items():          # every name of that module, the module's own
        if m == _EXPORTS[name]:            # name included (train, evaluate: the functions)
            globals()[n] = getattr(module, n)
    return globals()[name]


def __dir__():
    return sorted(set(globals()) | set(__all__))
