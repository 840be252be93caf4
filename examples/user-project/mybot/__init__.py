"""mybot: a user's own host code for a hilbridge arm (the example project of docs/testing.md)."""
