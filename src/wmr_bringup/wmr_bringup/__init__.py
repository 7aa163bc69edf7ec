"""The bring-up of the graph (docs/architecture.md, "Layouts")."""
