// The column kernel against a plain double loop, on random shapes (every row tail 0..15 and
// column counts 0..40) and leading dimensions, in both its dispatched and portable forms.
#include "epc/core/column_kernels.hpp"

#include <gtest/gtest.h>

#include <random>
#include <vector>

namespace epc {
namespace {

TEST(ColumnKernels, EqualThePlainProductOnRandomShapes) {
  std::mt19937 rng(3);
  std::normal_distribution<double> g(0.0, 1.0);
  std::uniform_int_distribution<int> rows_d(0, 70), cols_d(0, 40), pad_d(0, 5);
  for (int trial = 0; trial < 2000; ++trial) {
    const int rows = rows_d(rng), cols = cols_d(rng);
    const int ld = rows + pad_d(rng);
    std::vector<double> A(static_cast<std::size_t>(ld) * cols + 1), x(cols + 1), y0(rows + 1);
    for (double& a : A) a = g(rng);
    for (double& v : x) v = g(rng);
    for (double& v : y0) v = g(rng);
    for (const bool add : {false, true}) {
      std::vector<double> fast = y0, portable = y0;
      if (add) {
        ColumnsTimesAdd(A.data(), ld, rows, cols, x.data(), fast.data());
        ColumnsTimesAddPortable(A.data(), ld, rows, cols, x.data(), portable.data());
      } else {
        ColumnsTimes(A.data(), ld, rows, cols, x.data(), fast.data());
        ColumnsTimesPortable(A.data(), ld, rows, cols, x.data(), portable.data());
      }
      for (int i = 0; i < rows; ++i) {
        double exact = add ? y0[i] : 0.0, size = std::abs(exact);
        for (int j = 0; j < cols; ++j) {
          exact += A[i + static_cast<std::size_t>(j) * ld] * x[j];
          size += std::abs(A[i + static_cast<std::size_t>(j) * ld] * x[j]);
        }
        ASSERT_NEAR(fast[i], exact, 1e-13 * (1.0 + size)) << "rows " << rows << " cols " << cols;
        ASSERT_NEAR(portable[i], exact, 1e-13 * (1.0 + size)) << "rows " << rows;
      }
      // Nothing past the rows is written.
      EXPECT_EQ(fast[rows], y0[rows]);
      EXPECT_EQ(portable[rows], y0[rows]);
    }
  }
}

}  // namespace
}  // namespace epc
