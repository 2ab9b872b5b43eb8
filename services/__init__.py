"""mecanav's services: one sub-package per process, sharing only schemas/ and the runtime."""
