"""The case files shipped with xtalk (package data ``xtalk.cases``; see docs/architecture.md)."""
