#include "epc/core/column_kernels.hpp"

#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#include <immintrin.h>
#define EPC_HAVE_FMA_KERNEL 1
#else
#define EPC_HAVE_FMA_KERNEL 0
#endif

namespace epc {
namespace {

// kLen rows of accumulators over every column (the compiler keeps them in registers).
template <int kLen>
inline void PortableBlock(const double* A, Eigen::Index ld, int cols, const double* x, double* y,
                          bool add) {
  using Block = Eigen::Matrix<double, kLen, 1>;
  Eigen::Map<Block> out(y);
  Block acc = add ? Block(out) : Block::Zero();
  for (int j = 0; j < cols; ++j) acc += Eigen::Map<const Block>(A + j * ld) * x[j];
  out = acc;
}

void Portable(const double* A, Eigen::Index ld, int rows, int cols, const double* x, double* y,
              bool add) {
  int i = 0;
  for (; i + 16 <= rows; i += 16) PortableBlock<16>(A + i, ld, cols, x, y + i, add);
  if (i + 8 <= rows) {
    PortableBlock<8>(A + i, ld, cols, x, y + i, add);
    i += 8;
  }
  if (i + 4 <= rows) {
    PortableBlock<4>(A + i, ld, cols, x, y + i, add);
    i += 4;
  }
  if (i + 2 <= rows) {
    PortableBlock<2>(A + i, ld, cols, x, y + i, add);
    i += 2;
  }
  if (i < rows) {
    double acc = add ? y[i] : 0.0;
    for (int j = 0; j < cols; ++j) acc += A[i + j * ld] * x[j];
    y[i] = acc;
  }
}

#if EPC_HAVE_FMA_KERNEL
__attribute__((target("avx2,fma"))) void Fma(const double* A, Eigen::Index ld, int rows, int cols,
                                             const double* x, double* y, bool add) {
  int i = 0;
  for (; i + 16 <= rows; i += 16) {
    __m256d a0 = add ? _mm256_loadu_pd(y + i) : _mm256_setzero_pd();
    __m256d a1 = add ? _mm256_loadu_pd(y + i + 4) : _mm256_setzero_pd();
    __m256d a2 = add ? _mm256_loadu_pd(y + i + 8) : _mm256_setzero_pd();
    __m256d a3 = add ? _mm256_loadu_pd(y + i + 12) : _mm256_setzero_pd();
    const double* c = A + i;
    for (int j = 0; j < cols; ++j, c += ld) {
      const __m256d xj = _mm256_broadcast_sd(x + j);
      a0 = _mm256_fmadd_pd(_mm256_loadu_pd(c), xj, a0);
      a1 = _mm256_fmadd_pd(_mm256_loadu_pd(c + 4), xj, a1);
      a2 = _mm256_fmadd_pd(_mm256_loadu_pd(c + 8), xj, a2);
      a3 = _mm256_fmadd_pd(_mm256_loadu_pd(c + 12), xj, a3);
    }
    _mm256_storeu_pd(y + i, a0);
    _mm256_storeu_pd(y + i + 4, a1);
    _mm256_storeu_pd(y + i + 8, a2);
    _mm256_storeu_pd(y + i + 12, a3);
  }
  for (; i + 4 <= rows; i += 4) {
    __m256d a0 = add ? _mm256_loadu_pd(y + i) : _mm256_setzero_pd();
    const double* c = A + i;
    for (int j = 0; j < cols; ++j, c += ld) {
      a0 = _mm256_fmadd_pd(_mm256_loadu_pd(c), _mm256_broadcast_sd(x + j), a0);
    }
    _mm256_storeu_pd(y + i, a0);
  }
  for (; i < rows; ++i) {
    __m128d acc = _mm_set_sd(add ? y[i] : 0.0);
    for (int j = 0; j < cols; ++j) {
      acc = _mm_fmadd_sd(_mm_set_sd(A[i + j * ld]), _mm_set_sd(x[j]), acc);
    }
    y[i] = _mm_cvtsd_f64(acc);
  }
}

bool DetectFma() {
  __builtin_cpu_init();
  return __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
}
#else
bool DetectFma() { return false; }
#endif

// Read before its dynamic initialization (a static constructor in another file) it is false:
// the portable kernel, which is always correct.
const bool kUseFma = DetectFma();

inline void Dispatch(const double* A, Eigen::Index ld, int rows, int cols, const double* x,
                     double* y, bool add) {
#if EPC_HAVE_FMA_KERNEL
  if (kUseFma) {
    Fma(A, ld, rows, cols, x, y, add);
    return;
  }
#endif
  Portable(A, ld, rows, cols, x, y, add);
}

}  // namespace

void ColumnsTimes(const double* A, Eigen::Index ld, int rows, int cols, const double* x,
                  double* y) {
  Dispatch(A, ld, rows, cols, x, y, false);
}

void ColumnsTimesAdd(const double* A, Eigen::Index ld, int rows, int cols, const double* x,
                     double* y) {
  Dispatch(A, ld, rows, cols, x, y, true);
}

bool ColumnKernelsUseFma() { return kUseFma; }

void ColumnsTimesPortable(const double* A, Eigen::Index ld, int rows, int cols, const double* x,
                          double* y) {
  Portable(A, ld, rows, cols, x, y, false);
}

void ColumnsTimesAddPortable(const double* A, Eigen::Index ld, int rows, int cols, const double* x,
                             double* y) {
  Portable(A, ld, rows, cols, x, y, true);
}

}  // namespace epc
