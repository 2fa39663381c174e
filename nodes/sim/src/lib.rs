//! Headless simulator core (see issue "Headless simulator").
