//! Small helpers that generated code calls.

/// `q` as a fixed-size array reference.
///
/// # Panics
/// If `q.len() != N`: the caller passed the wrong number of coordinates.
pub fn fixed<T, const N: usize>(q: &[T]) -> &[T; N] {
    let len = q.len();
    q.try_into()
        .unwrap_or_else(|_| panic!("expected {N} coordinates, got {len}"))
}

/// `columns` as a fixed-size mutable array reference.
///
/// # Panics
/// If `columns.len() != N`.
pub fn fixed_mut<T, const N: usize>(columns: &mut [T]) -> &mut [T; N] {
    let len = columns.len();
    columns
        .try_into()
        .unwrap_or_else(|_| panic!("expected {N} Jacobian columns, got {len}"))
}
