#pragma once
/// @file
/// The one dense kernel of the EPC query's hot path: a column-major matrix-vector product over
/// a short block of rows, `y = A x` or `y += A x`, for the shared offsets (the
/// UnconstrainedOptimumMap) and the stored-law checks (KktQuery's blocks of R s and M^-1 s).
///
/// The blocks are short (16 rows at the early-exit granularity) and the products small (tens of
/// columns), where a general BLAS-style product spends more in dispatch than in arithmetic. The
/// kernel keeps 16 rows of accumulators in registers and streams the columns. On x86-64 CPUs with
/// AVX2 and FMA it runs a 4-wide fused multiply-add version, chosen once at start-up from the
/// CPU (the library itself is built for the baseline ISA, so one binary runs everywhere); elsewhere
/// the portable version, which the compiler vectorizes for the baseline. Both sum each entry over
/// the columns in the same order; the fused version rounds once per term instead of twice
/// (tests/core checks them against each other to 1e-13 relative).

#include <Eigen/Core>

namespace epc {

/// y[0..rows) = sum_j A[0..rows, j] x[j], A column-major with leading dimension `ld`, `cols`
/// columns. `y` must not alias A or x. Does not allocate.
void ColumnsTimes(const double* A, Eigen::Index ld, int rows, int cols, const double* x, double* y);

/// y[0..rows) += sum_j A[0..rows, j] x[j] (as ColumnsTimes).
void ColumnsTimesAdd(const double* A, Eigen::Index ld, int rows, int cols, const double* x,
                     double* y);

/// True if the AVX2/FMA version runs on this CPU.
bool ColumnKernelsUseFma();

/// The portable versions, whatever the CPU (for tests and benchmarks).
void ColumnsTimesPortable(const double* A, Eigen::Index ld, int rows, int cols, const double* x,
                          double* y);
void ColumnsTimesAddPortable(const double* A, Eigen::Index ld, int rows, int cols, const double* x,
                             double* y);

}  // namespace epc
