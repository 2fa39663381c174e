//! Node runtime (placeholder: filled by the runtime work).
