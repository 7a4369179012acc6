#pragma once
/// @file
/// The byte encoding of what ranks exchange: fixed-width integers and IEEE doubles copied as they
/// are in memory (every rank of a job runs the same binary on the same architecture), strings and
/// vectors prefixed by their length. Doubles travel bit for bit, so a result decoded on another
/// rank is the one computed.

#include <Eigen/Core>
#include <cstdint>
#include <cstring>
#include <stdexcept>
#include <string>
#include <string_view>
#include <type_traits>
#include <vector>

namespace epc::distributed {

/// Appends values to a byte string.
class ByteWriter {
 public:
  template <class T>
  requires std::is_arithmetic_v<T>
  void Put(T v) { bytes_.append(reinterpret_cast<const char*>(&v), sizeof v); }
  void PutString(std::string_view s) {
    Put<std::uint64_t>(s.size());
    bytes_.append(s);
  }
  template <class T>
  void PutVector(const std::vector<T>& v) {
    Put<std::uint64_t>(v.size());
    for (const T& x : v) Put<T>(x);
  }
  void PutMatrix(const Eigen::MatrixXd& m) {
    Put<std::int64_t>(m.rows());
    Put<std::int64_t>(m.cols());
    bytes_.append(reinterpret_cast<const char*>(m.data()),
                  static_cast<std::size_t>(m.size()) * sizeof(double));
  }
  void PutVectorXd(const Eigen::VectorXd& v) { PutMatrix(v); }
  const std::string& bytes() const { return bytes_; }
  std::string Take() { return std::move(bytes_); }

 private:
  std::string bytes_;
};

/// Reads what a ByteWriter wrote, in the same order.
/// @throws std::runtime_error on a truncated or malformed message.
class ByteReader {
 public:
  explicit ByteReader(std::string_view bytes) : bytes_(bytes) {}
  template <class T>
  requires std::is_arithmetic_v<T> T Get() {
    T v;
    std::memcpy(&v, Take(sizeof v), sizeof v);
    return v;
  }
  std::string GetString() {
    const auto n = Size(1);
    return std::string(Take(n), n);
  }
  template <class T>
  std::vector<T> GetVector() {
    std::vector<T> v(Size(sizeof(T)));
    for (T& x : v) x = Get<T>();
    return v;
  }
  Eigen::MatrixXd GetMatrix() {
    const auto rows = Get<std::int64_t>(), cols = Get<std::int64_t>();
    if (rows < 0 || cols < 0 || (cols > 0 && rows > static_cast<std::int64_t>(left()) / 8 / cols)) {
      throw std::runtime_error("distributed: malformed matrix in a message");
    }
    Eigen::MatrixXd m(rows, cols);
    std::memcpy(m.data(), Take(static_cast<std::size_t>(m.size()) * sizeof(double)),
                static_cast<std::size_t>(m.size()) * sizeof(double));
    return m;
  }
  Eigen::VectorXd GetVectorXd() {
    const Eigen::MatrixXd m = GetMatrix();
    if (m.cols() != 1 && m.size() != 0) {
      throw std::runtime_error("distributed: expected a vector in a message");
    }
    return Eigen::Map<const Eigen::VectorXd>(m.data(), m.size());
  }
  std::size_t left() const { return bytes_.size() - at_; }

 private:
  std::size_t Size(std::size_t element) {
    const auto n = Get<std::uint64_t>();
    if (n > left() / element) throw std::runtime_error("distributed: truncated message");
    return static_cast<std::size_t>(n);
  }
  const char* Take(std::size_t n) {
    if (n > left()) throw std::runtime_error("distributed: truncated message");
    const char* p = bytes_.data() + at_;
    at_ += n;
    return p;
  }
  std::string_view bytes_;
  std::size_t at_ = 0;
};

}  // namespace epc::distributed
