#include "modbus_link.hpp"

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>

namespace seamtrack::hal::modbus {

void set_timeouts(modbus_t* ctx, double response_timeout_s) noexcept {
  const double whole = std::floor(response_timeout_s);
  const auto sec = static_cast<std::uint32_t>(whole);
  const auto usec = static_cast<std::uint32_t>(std::lround((response_timeout_s - whole) * 1e6));
  modbus_set_response_timeout(ctx, sec, usec >= 1000000U ? 999999U : usec);
  // The byte timeout bounds the wait for the rest of a reply once it started.
  modbus_set_byte_timeout(ctx, sec, usec >= 1000000U ? 999999U : usec);
}

modbus_t* new_context(const Endpoint& ep, std::string& error) {
  const std::string port = std::to_string(ep.port);
  modbus_t* ctx = modbus_new_tcp_pi(ep.host.c_str(), port.c_str());
  if (ctx == nullptr) {
    error = "cannot create a libmodbus context for " + ep.host + ":" + port + " (" + modbus_strerror(errno) + ")";
    return nullptr;
  }
  if (modbus_set_slave(ctx, ep.unit_id) != 0) {
    error = "unit_id " + std::to_string(ep.unit_id) + " refused by libmodbus (" + modbus_strerror(errno) + ")";
    modbus_free(ctx);
    return nullptr;
  }
  modbus_set_error_recovery(ctx, MODBUS_ERROR_RECOVERY_NONE);
  set_timeouts(ctx, ep.response_timeout_s);
  return ctx;
}

std::string open_pair(const Endpoint& ep, const std::string& who, const char* second_purpose, const char* peer,
                      modbus_t*& io, modbus_t*& second) {
  std::string err;
  if (!(io = new_context(ep, err)) || !(second = new_context(ep, err))) return who + ": " + err;
  const std::string where = ep.host + ":" + std::to_string(ep.port);
  if (modbus_connect(io) != 0)
    return who + ": cannot connect to " + where + " (" + modbus_strerror(errno) + "; " + who + ".host / port)";
  if (modbus_connect(second) != 0)
    return who + ": cannot open the second (" + second_purpose + ") connection to " + where + " (" +
           modbus_strerror(errno) + "; " + peer + " must accept two clients)";
  return "";
}

void free_context(modbus_t*& ctx) noexcept {
  if (ctx == nullptr) return;
  modbus_close(ctx);
  modbus_free(ctx);
  ctx = nullptr;
}

bool is_transport_error(int err) noexcept {
  switch (err) {
    case EMBXILFUN:
    case EMBXILADD:
    case EMBXILVAL:
    case EMBXSFAIL:
    case EMBXACK:
    case EMBXSBUSY:
    case EMBXNACK:
    case EMBXMEMPAR:
    case EMBXGPATH:
    case EMBXGTAR:
      return false;
    default:
      return true;
  }
}

bool is_peer_gone(int err) noexcept {
  switch (err) {
    case ECONNRESET:
    case EPIPE:
    case ECONNREFUSED:
    case ENOTCONN:
    case ECONNABORTED:
    case EHOSTUNREACH:
    case ENETUNREACH:
    case EBADF: return true;
    default: return false;
  }
}

const char* error_class(int err) noexcept {
  if (!is_transport_error(err)) return "the server refused the request";
  switch (err) {
    case ETIMEDOUT: return "no reply within the response timeout";
    case ECONNRESET:
    case EPIPE:
    case ECONNREFUSED:
    case ENOTCONN:
    case EBADF: return "connection lost";
    case EMBBADDATA:
    case EMBBADCRC:
    case EMBBADEXC:
    case EMBMDATA:
    case EMBBADSLAVE:
    case EMBUNKEXC: return "malformed reply";
    default: return "communication error";
  }
}

}  // namespace seamtrack::hal::modbus
