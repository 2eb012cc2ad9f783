"""Shared test fixtures (detectors backends): tiny self-built models and the
conformance overrides (``conformance_<kind>_<name>``) that point at them."""

from __future__ import annotations
