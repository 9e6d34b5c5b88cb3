"""Shared test helpers: app and server factories, browser launch, API clients."""
