"""The scenario language: YAML with source spans, the format's models, the STL/expression AST, its parser and
printer."""
