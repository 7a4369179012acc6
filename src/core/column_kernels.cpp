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
// The last 1..15 rows in one pass over the columns: kVectors accumulators of 4 rows, the last one
// masked to the rows that exist (masked-out lanes are neither read nor written).
template <int kVectors>
__attribute__((target("avx2,fma"))) inline void FmaTailVectors(const double* A, Eigen::Index ld,
                                                               int rows, int cols, const double* x,
                                                               double* y, bool add) {
  const int last = rows - 4 * (kVectors - 1);  // 1..4 rows in the last vector
  const __m256i mask = _mm256_setr_epi64x(last > 0 ? -1 : 0, last > 1 ? -1 : 0, last > 2 ? -1 : 0,
                                          last > 3 ? -1 : 0);
  __m256d acc[kVectors];
  for (int v = 0; v < kVectors; ++v) {
    const bool tail = v == kVectors - 1;
    acc[v] = !add   ? _mm256_setzero_pd()
             : tail ? _mm256_maskload_pd(y + 4 * v, mask)
                    : _mm256_loadu_pd(y + 4 * v);
  }
  const double* c = A;
  for (int j = 0; j < cols; ++j, c += ld) {
    const __m256d xj = _mm256_broadcast_sd(x + j);
    for (int v = 0; v < kVectors - 1; ++v) {
      acc[v] = _mm256_fmadd_pd(_mm256_loadu_pd(c + 4 * v), xj, acc[v]);
    }
    acc[kVectors - 1] =
        _mm256_fmadd_pd(_mm256_maskload_pd(c + 4 * (kVectors - 1), mask), xj, acc[kVectors - 1]);
  }
  for (int v = 0; v < kVectors - 1; ++v) _mm256_storeu_pd(y + 4 * v, acc[v]);
  _mm256_maskstore_pd(y + 4 * (kVectors - 1), mask, acc[kVectors - 1]);
}

__attribute__((target("avx2,fma"))) void FmaTail(const double* A, Eigen::Index ld, int rows,
                                                 int cols, const double* x, double* y, bool add) {
  switch ((rows + 3) / 4) {
    case 1:
      FmaTailVectors<1>(A, ld, rows, cols, x, y, add);
      break;
    case 2:
      FmaTailVectors<2>(A, ld, rows, cols, x, y, add);
      break;
    case 3:
      FmaTailVectors<3>(A, ld, rows, cols, x, y, add);
      break;
    default:
      FmaTailVectors<4>(A, ld, rows, cols, x, y, add);
      break;
  }
}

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
  if (i < rows) FmaTail(A + i, ld, rows - i, cols, x, y + i, add);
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
