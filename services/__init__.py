"""mecanav's services: one sub-package per process, sharing schemas and runtime."""
