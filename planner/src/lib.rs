//! D* Lite path planner on an 8-connected grid with obstacle inflation
