//! Paths with exact derivatives and the Lyapunov path-following laws for unicycles and quadrotors.
