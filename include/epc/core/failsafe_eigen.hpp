#pragma once
// Eigen storage that stays valid when an allocation fails.
//
// Eigen 3.4's DenseStorage::resize frees the old block before allocating the new one and does not
// reset its pointer when that allocation throws std::bad_alloc: a matrix that held data and is
// resized (or assigned a value of another size) under a memory limit keeps a pointer to freed
// memory, and its destructor frees it again. Objects that outlive a failed call (members, database
// elements) therefore never reallocate in place: the new value is built apart and swapped in, so a
// failure leaves the old value untouched and a success costs no copy. The same holds for a
// factorization, which resizes its own storage before factoring.

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <utility>

namespace epc {

/// Gives `m` the size rows x cols (contents unspecified, as Eigen's resize): on std::bad_alloc `m`
/// keeps its old size and data. No allocation when the size is unchanged.
template <class Derived>
void FailsafeResize(Eigen::PlainObjectBase<Derived>* m, Eigen::Index rows, Eigen::Index cols) {
  if (m->rows() == rows && m->cols() == cols) return;
  Derived fresh(rows, cols);
  m->derived().swap(fresh);
}

/// FailsafeResize for a vector.
template <class Derived>
void FailsafeResize(Eigen::PlainObjectBase<Derived>* v, Eigen::Index size) {
  if (v->size() == size) return;
  Derived fresh(size);
  v->derived().swap(fresh);
}

/// `*m = value` where a failed allocation leaves `*m` unchanged. In place (no allocation) when
/// the size is unchanged.
template <class Derived, class Value>
void FailsafeAssign(Eigen::PlainObjectBase<Derived>* m, const Value& value) {
  if (m->rows() == value.rows() && m->cols() == value.cols()) {
    m->derived() = value;
    return;
  }
  Derived fresh(value);
  m->derived().swap(fresh);
}

/// `decomposition->compute(a)` where a failed allocation leaves `*decomposition` unchanged: in
/// place (no allocation) when `a` has the size already factored, else factored apart and moved in.
/// For any Eigen decomposition with compute() and rows() (LLT, LDLT, ...).
template <class Decomposition, class Input>
void FailsafeCompute(Decomposition* decomposition, const Eigen::EigenBase<Input>& a) {
  if (decomposition->rows() == a.rows()) {
    decomposition->compute(a);
    return;
  }
  Decomposition fresh(a);
  *decomposition = std::move(fresh);
}

}  // namespace epc
