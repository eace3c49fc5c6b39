#pragma once
// Small RAII wrappers over the HDF5 C API (DESIGN.md "Study layer": HighFive is not
// packaged on Debian 12, and the C++ API of libhdf5 reports errors awkwardly). Each wrapper
// owns one hid_t; every failing call becomes a study::Hdf5Error naming the operation, the
// file and the object, so callers never test return codes. HDF5's automatic error printing
// is switched off: an error is reported once, by the exception, not dumped on stderr.
//
// Datasets are written contiguous and uncompressed: result files are small and a plain
// layout keeps them readable by any tool (h5py, h5dump, ParaView).
//
// The Debian build of libhdf5 is not thread-safe. Hold h5::lock() around any use of these
// wrappers that may run concurrently with another thread's (the study layer's entry points
// write_result, read_result and SnapshotWriter take it themselves).
#include <hdf5.h>

#include <cstddef>
#include <cstdint>
#include <mutex>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace study {

class Hdf5Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

namespace h5 {

// Serialises all HDF5 calls of this process (recursive: entry points nest).
std::unique_lock<std::recursive_mutex> lock();

// Switches off HDF5's automatic error printing (idempotent; every File factory calls it).
void silence_errors();

// True if `path` starts with an HDF5 signature (false for a missing or foreign file).
bool is_hdf5(const std::string& path);

// Why an existing file cannot be opened for reading by this process ("Permission
// denied"), or "" when it can (or does not exist). is_hdf5 says false for such a file, as
// for a foreign one; a file that cannot be read is not thereby corrupt, so the callers
// that judge files (the point cache, checkpoints) ask this first and never quarantine it.
std::string unreadable_reason(const std::string& path);

// A whole-file checksum, the seal. Every file built in memory (File::create_in_memory:
// cache records, checkpoints, the report's table) is written behind a block of kSealBytes
// that holds its seal: a magic line, the file's length and the FNV-1a 64 of every byte
// after the block. HDF5 looks for its signature at byte 0, 512, 1024, ..., so it reads
// such a file as one with a user block, which it never reads itself. open_read_only
// checks the seal before HDF5 parses anything, because the file format libhdf5 1.10
// writes by default has no checksums on its metadata: a flipped byte there can crash the
// library inside a read (a review in session 34 flipped each of 2,070 bytes of a cache
// record in turn: 9 flips segfaulted in H5T__conv_vlen and one never returned; the
// record's digest of its values is only checked after the reads). A file whose HDF5
// signature is at its first byte has no seal (written before it, or by another tool):
// open_read_only reads it as it is (the report's older tables, tests' hand-made files),
// while cache records and checkpoints are opened with open_sealed_read_only, which
// refuses it unparsed.
inline constexpr std::size_t kSealBytes = 512;
// Seals an HDF5 image: puts the block in front of it (an image starting with the HDF5
// signature) or rewrites the seal of one already behind a block (a sealed file changed in
// place, as the tests do). Throws std::logic_error for anything else.
void seal_image(std::vector<unsigned char>& image);
// "" when `path` has no seal (its HDF5 signature at byte 0) or its seal matches its
// bytes; otherwise what does not match ("its seal says 10240 bytes, the file has 5120",
// ...). Throws std::system_error when the file cannot be read.
std::string seal_mismatch(const std::string& path);
// True where `path` is a sealed file whose seal matches its bytes; false for a missing,
// unreadable, unsealed or damaged one.
bool has_intact_seal(const std::string& path);
// True where `path` starts with the HDF5 signature itself: an HDF5 file without a seal.
bool is_unsealed_hdf5(const std::string& path);

// Owns one HDF5 identifier and releases it with the matching H5?close function.
class Handle {
 public:
  using Closer = herr_t (*)(hid_t);
  Handle() noexcept = default;
  Handle(hid_t id, Closer closer) noexcept : id_(id), closer_(closer) {}
  Handle(Handle&& o) noexcept;
  Handle& operator=(Handle&& o) noexcept;
  Handle(const Handle&) = delete;
  Handle& operator=(const Handle&) = delete;
  ~Handle() { close(); }

  hid_t get() const noexcept { return id_; }
  bool valid() const noexcept { return id_ >= 0; }
  // Closes now and returns the closer's status (destructors ignore it).
  herr_t close() noexcept;

 private:
  hid_t id_ = H5I_INVALID_HID;
  Closer closer_ = nullptr;
};

// A dataspace: the shape of a dataset or attribute.
class Dataspace {
 public:
  static Dataspace scalar();
  static Dataspace simple(const std::vector<hsize_t>& dims);
  explicit Dataspace(Handle h) : h_(std::move(h)) {}
  hid_t id() const { return h_.get(); }
  std::vector<hsize_t> dims() const;

 private:
  Handle h_;
};

// Anything that carries attributes: a file (its root group), a group or a dataset.
class Object {
 public:
  hid_t id() const { return h_.get(); }
  const std::string& file_name() const { return file_; }
  const std::string& path() const { return path_; }  // inside the file; "/" for the root

  bool has_attribute(const std::string& name) const;
  // Writers replace an existing attribute of the same name. Strings are variable-length
  // UTF-8 (no 64 KiB header limit for the scene JSON); readers also accept fixed length.
  void write_string_attribute(const std::string& name, const std::string& value);
  void write_double_attribute(const std::string& name, double value);
  void write_int64_attribute(const std::string& name, std::int64_t value);
  // Readers check the attribute is one value of the right type class.
  std::string read_string_attribute(const std::string& name) const;
  double read_double_attribute(const std::string& name) const;
  std::int64_t read_int64_attribute(const std::string& name) const;

 protected:
  Object(Handle h, std::string file, std::string path)
      : h_(std::move(h)), file_(std::move(file)), path_(std::move(path)) {}
  std::string child_path(const std::string& name) const;
  [[noreturn]] void fail(const char* op, const std::string& object) const;
  void check(long long status, const char* op, const std::string& object) const {
    if (status < 0) fail(op, object);
  }

  Handle h_;
  std::string file_;
  std::string path_;
};

class Dataset : public Object {
 public:
  std::vector<hsize_t> dims() const;

 private:
  friend class Group;
  using Object::Object;
};

class Group : public Object {
 public:
  Group create_group(const std::string& name);
  Group open_group(const std::string& name) const;
  bool exists(const std::string& name) const;  // a link of that name in this group
  Dataset open_dataset(const std::string& name) const;

  // 1-D datasets.
  Dataset write_doubles(const std::string& name, const std::vector<double>& v);
  Dataset write_uint8s(const std::string& name, const std::vector<std::uint8_t>& v);
  Dataset write_uint32s(const std::string& name, const std::vector<std::uint32_t>& v);
  Dataset write_int64s(const std::string& name, const std::vector<std::int64_t>& v);
  std::vector<double> read_doubles(const std::string& name) const;
  std::vector<std::uint8_t> read_uint8s(const std::string& name) const;
  std::vector<std::uint32_t> read_uint32s(const std::string& name) const;
  std::vector<std::int64_t> read_int64s(const std::string& name) const;

  // 2-D (rows x cols) double datasets from / into a row-major vector; the reader throws
  // unless the dataset has exactly `cols` columns.
  Dataset write_doubles_2d(const std::string& name, const std::vector<double>& row_major,
                           std::size_t cols);
  std::vector<double> read_doubles_2d(const std::string& name, std::size_t cols) const;

 protected:
  using Object::Object;

 private:
  template <class T>
  Dataset write_array(const std::string& name, const T* data, const std::vector<hsize_t>& dims);
  template <class T>
  std::vector<T> read_array(const std::string& name, int rank, std::size_t cols) const;
};

class File : public Group {
 public:
  static File create(const std::string& path);  // fails if the file already exists
  // A file built in memory (the core driver without a backing store), named `path` in
  // messages: nothing reaches the disk until write_atomically. The atomic writers (results,
  // checkpoints, the report's table) use it so that a full disk is an ordinary write error:
  // HDF5 writing to disk itself, a failing H5Fclose (ENOSPC) left the file open in the
  // library, whose clean-up at exit then crashed (exit 139 after a study that had
  // succeeded; found in a review in session 29).
  static File create_in_memory(const std::string& path);
  // This in-memory file's bytes, sealed (seal_image), the file closed.
  std::vector<unsigned char> image_and_close();
  // The image written with write_file_atomically (replace false: only where no file is
  // there yet, false otherwise). Throws std::system_error naming the file or Hdf5Error.
  bool write_atomically(const std::string& path, bool replace = true);
  // Checks the seal first (seal_mismatch): a mismatch is an Hdf5Error saying the file is
  // damaged, and HDF5 never opens it.
  static File open_read_only(const std::string& path);
  // As open_read_only, and a file without a seal (its HDF5 signature at byte 0) is refused
  // too, as "damaged or foreign": cache records and checkpoints. Until session 36 such a
  // file was read as one written before the seal, and a flipped byte in its metadata could
  // still crash libhdf5 (3 of 300 flips: a review); every tracked record was sealed then
  // (scripts/seal_legacy_records.py, which seals a checked old cache the same way).
  static File open_sealed_read_only(const std::string& path);
  // Does not check the seal, and HDF5 rewrites a sealed file's superblock (its base
  // address) even when nothing else changes, so the seal no longer matches: whoever opens
  // a sealed file this way reseals it (seal_image) or means to damage it (the tests).
  // The study layer opens only its own unsealed files so (snapshots).
  static File open_read_write(const std::string& path);

  void flush();
  // Closes now, reporting a failure the destructor would swallow. The file uses the
  // "strong" close degree: once this returns the descriptor is closed even if a Group or
  // Dataset wrapper is still alive (its later use then throws), so callers may fsync and
  // rename right after.
  void close();

 private:
  using Group::Group;
  static File open(const std::string& path, unsigned flags, const char* op);
};

}  // namespace h5

// File-system helpers shared by the atomic writers (result files, XDMF).
// A unique sibling of `path` for a temporary: path + ".tmp.<pid>.<random hex>".
std::string temp_sibling_path(const std::string& path);
// fsync the directory holding `path` (so a rename into it is durable; best effort).
void fsync_parent_dir(const std::string& path);
// Writes size bytes to a new unique temporary beside `path` (temp_sibling_path) and fsyncs
// it; returns its name. Throws std::system_error naming it (nothing left behind).
std::string write_temporary(const std::string& path, const void* data, std::size_t size);
// The atomic writers' one commit: write_temporary, then rename it to `path` (replace), or
// only where no file is there yet (replace false: false returned, nothing left behind),
// then fsync_parent_dir. Throws std::system_error naming the file (the temporary removed).
bool write_file_atomically(const std::string& path, const void* data, std::size_t size, bool replace = true);
// rename(2), throwing std::system_error; atomic within one file system.
void rename_file(const std::string& from, const std::string& to);
// The same, but only where `to` does not exist: false (and `from` left in place) if it
// does. renameat2(RENAME_NOREPLACE), else link(2) + unlink(2) on file systems without it;
// either way a file already at `to` is never replaced.
bool rename_file_unless_present(const std::string& from, const std::string& to);

}  // namespace study
