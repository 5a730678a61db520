#pragma once
// What the kernel knows of a TCP socket, in a file of its own: <linux/tcp.h> (TCP_INFO's full
// struct) cannot be included beside <netinet/tcp.h>, which Asio includes.

#include <cstdint>
#include <optional>

namespace ego3dpose::publish {

// Bytes of this connection the peer has acknowledged (tcpi_bytes_acked); nullopt when the kernel
// does not say. A client that reads makes it grow; one that never reads stops it once its
// receive window is full.
std::optional<uint64_t> bytes_acked(int fd);

// Makes close() reset the connection and drop unsent bytes at once (SO_LINGER 0), instead of the
// kernel retrying them for minutes to a peer that does not read.
void discard_unsent_on_close(int fd);

}  // namespace ego3dpose::publish
