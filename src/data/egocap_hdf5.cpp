// read_egocap_hdf5 (egocap.hpp): EgoTAP's training annotations through the HDF5 C API.
#include <cmath>
#include <fstream>
#include <limits>

#include <hdf5.h>

#include <ego3dpose/data/egocap.hpp>
#include <ego3dpose/data/unrealego_format.hpp>

namespace ego3dpose::data {
namespace {

// Owns one HDF5 identifier and closes it with the matching H5?close on every path out.
class H5Handle {
 public:
  using Close = herr_t (*)(hid_t);
  H5Handle(hid_t id, Close close) : id_(id), close_(close) {}
  ~H5Handle() {
    if (id_ >= 0) close_(id_);
  }
  H5Handle(const H5Handle&) = delete;
  H5Handle& operator=(const H5Handle&) = delete;

  hid_t get() const { return id_; }
  bool valid() const { return id_ >= 0; }

 private:
  hid_t id_;
  Close close_;
};

// Turns libhdf5's automatic error printing (to stderr) off for this thread while alive and
// restores what was set: its errors reach the caller only as our DatasetError.
class QuietHdf5Errors {
 public:
  QuietHdf5Errors() {
    H5Eget_auto2(H5E_DEFAULT, &func_, &data_);
    H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  }
  ~QuietHdf5Errors() { H5Eset_auto2(H5E_DEFAULT, func_, data_); }
  QuietHdf5Errors(const QuietHdf5Errors&) = delete;
  QuietHdf5Errors& operator=(const QuietHdf5Errors&) = delete;

 private:
  H5E_auto2_t func_ = nullptr;
  void* data_ = nullptr;
};

// Above this many elements a dataset is not EgoCap's (the real one has ~10^5 frames × 72).
constexpr hsize_t kMaxElements = hsize_t{1} << 28;

enum class Kind { kCoordinates, kIndex };

struct Array {
  std::vector<hsize_t> dims;
  std::vector<double> values;  // row-major, converted by libhdf5
};

std::string shape_text(const std::vector<hsize_t>& dims) {
  if (dims.empty()) return "a scalar";
  std::string s;
  for (size_t i = 0; i < dims.size(); ++i)
    s += (i ? "x" : "") + std::to_string(dims[i]);
  return s;
}

std::string type_text(hid_t type) {
  const size_t bits = 8 * H5Tget_size(type);
  switch (H5Tget_class(type)) {
    case H5T_FLOAT:
      return "float" + std::to_string(bits);
    case H5T_INTEGER:
      return (H5Tget_sign(type) == H5T_SGN_NONE ? "uint" : "int") + std::to_string(bits);
    case H5T_STRING:
      return "string";
    case H5T_COMPOUND:
      return "compound";
    default:
      return "a non-numeric type";
  }
}

Array read_array(hid_t file, const std::string& path, const char* name, Kind kind) {
  const std::string what = path + ": dataset '" + name + "'";
  if (H5Lexists(file, name, H5P_DEFAULT) <= 0) throw DatasetError(what + " is missing");
  const H5Handle dataset(H5Dopen2(file, name, H5P_DEFAULT), H5Dclose);
  if (!dataset.valid()) throw DatasetError(what + " cannot be opened as a dataset");
  const H5Handle type(H5Dget_type(dataset.get()), H5Tclose);
  const H5Handle space(H5Dget_space(dataset.get()), H5Sclose);
  if (!type.valid() || !space.valid()) throw DatasetError(what + ": cannot read its type or shape");

  const H5T_class_t type_class = H5Tget_class(type.get());
  const size_t type_size = H5Tget_size(type.get());
  const bool is_float = type_class == H5T_FLOAT && (type_size == 4 || type_size == 8);
  const bool ok = kind == Kind::kCoordinates ? is_float : (is_float || type_class == H5T_INTEGER);
  if (!ok) {
    throw DatasetError(what + " has type " + type_text(type.get()) + "; expected " +
                       (kind == Kind::kCoordinates ? "float32 or float64" : "an integer type"));
  }

  const int rank = H5Sget_simple_extent_ndims(space.get());
  if (rank < 0 || rank > 8) throw DatasetError(what + ": cannot read its shape");
  Array out;
  out.dims.resize(static_cast<size_t>(rank));
  if (rank > 0 && H5Sget_simple_extent_dims(space.get(), out.dims.data(), nullptr) < 0) {
    throw DatasetError(what + ": cannot read its shape");
  }
  hsize_t count = 1;
  for (hsize_t d : out.dims) {
    if (d != 0 && count > kMaxElements / d) {
      throw DatasetError(what + " has shape " + shape_text(out.dims) + ": too large");
    }
    count *= d;
  }
  out.values.resize(static_cast<size_t>(count));
  if (count > 0 && H5Dread(dataset.get(), H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT,
                           out.values.data()) < 0) {
    throw DatasetError(what + " cannot be read");
  }
  return out;
}

// `dims` must be N followed by `tail` (N ≥ 0 any).
void expect_shape(const Array& a, const std::vector<hsize_t>& tail, const std::string& path,
                  const char* name, const char* expected) {
  bool ok = a.dims.size() == tail.size() + 1;
  for (size_t i = 0; ok && i < tail.size(); ++i)
    ok = a.dims[i + 1] == tail[i];
  if (!ok) {
    throw DatasetError(path + ": dataset '" + name + "' has shape " + shape_text(a.dims) +
                       "; expected " + expected);
  }
}

int index_value(double v, const std::string& path, const char* name, size_t frame) {
  if (!std::isfinite(v) || v != std::floor(v) || v < std::numeric_limits<int>::min() ||
      v > std::numeric_limits<int>::max()) {
    throw DatasetError(path + ": dataset '" + name + "', frame " + std::to_string(frame) + ": " +
                       std::to_string(v) + " is not a whole number in int range");
  }
  return static_cast<int>(v);
}

void expect_finite(const Array& a, const std::string& path, const char* name) {
  const size_t per_frame = a.dims.empty() || a.dims[0] == 0 ? 1 : a.values.size() / a.dims[0];
  for (size_t i = 0; i < a.values.size(); ++i) {
    if (!std::isfinite(a.values[i])) {
      throw DatasetError(path + ": dataset '" + name + "', frame " + std::to_string(i / per_frame) +
                         ": a value is not finite");
    }
  }
}

}  // namespace

std::vector<EgoCapTrainingFrame> read_egocap_hdf5(const std::string& path) {
  if (!std::ifstream(path)) throw DatasetError(path + ": cannot open");
  const QuietHdf5Errors quiet;
  if (H5Fis_hdf5(path.c_str()) <= 0) throw DatasetError(path + ": not an HDF5 file");
  const H5Handle file(H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose);
  if (!file.valid()) throw DatasetError(path + ": cannot open as HDF5");

  const hsize_t J = kEgoCapJoints;
  const Array pose_2d = read_array(file.get(), path, "pose_2d", Kind::kCoordinates);
  expect_shape(pose_2d, {2, J, 2}, path, "pose_2d", "Nx2x18x2 (frame, camera, joint, x/y)");
  const Array pose_3d = read_array(file.get(), path, "pose_3d", Kind::kCoordinates);
  expect_shape(pose_3d, {J, 3}, path, "pose_3d", "Nx18x3 (frame, joint, xyz in mm)");
  const Array subject = read_array(file.get(), path, "subject_index", Kind::kIndex);
  if (subject.dims.size() == 2) {
    expect_shape(subject, {1}, path, "subject_index", "N or Nx1");
  } else {
    expect_shape(subject, {}, path, "subject_index", "N or Nx1");
  }
  const Array frame = read_array(file.get(), path, "frame_index", Kind::kIndex);
  expect_shape(frame, {2}, path, "frame_index", "Nx2 (frame, camera)");

  const hsize_t n = pose_2d.dims[0];
  if (pose_3d.dims[0] != n || subject.dims[0] != n || frame.dims[0] != n) {
    throw DatasetError(path + ": the datasets disagree on the number of frames: pose_2d " +
                       std::to_string(n) + ", pose_3d " + std::to_string(pose_3d.dims[0]) +
                       ", subject_index " + std::to_string(subject.dims[0]) + ", frame_index " +
                       std::to_string(frame.dims[0]));
  }
  expect_finite(pose_2d, path, "pose_2d");
  expect_finite(pose_3d, path, "pose_3d");

  std::vector<EgoCapTrainingFrame> out(static_cast<size_t>(n));
  for (size_t i = 0; i < out.size(); ++i) {
    EgoCapTrainingFrame& f = out[i];
    f.subject = index_value(subject.values[i], path, "subject_index", i);
    for (size_t c = 0; c < 2; ++c) {
      f.frame[c] = index_value(frame.values[2 * i + c], path, "frame_index", i);
      const double* p = &pose_2d.values[((i * 2 + c) * J) * 2];
      for (size_t j = 0; j < J; ++j) {
        f.joints_px[c].emplace_back(kEgoCapSensorWidth * p[2 * j],
                                    kEgoCapSensorHeight * p[2 * j + 1]);
      }
    }
    const double* q = &pose_3d.values[i * J * 3];
    for (size_t j = 0; j < J; ++j)
      f.joints_m.emplace_back(0.001 * q[3 * j], 0.001 * q[3 * j + 1], -0.001 * q[3 * j + 2]);
  }
  return out;
}

}  // namespace ego3dpose::data
