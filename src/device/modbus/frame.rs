//! Modbus application frames: requests encoded with `rmodbus`, replies checked strictly here
//! (length, CRC, unit, function, byte count, echo) before `rmodbus` reads the data out of them.
//!
//! Two framings: RTU (`unit, PDU, CRC-16 low byte first`) and TCP (`MBAP header: transaction id,
//! protocol 0, length, unit; then the PDU`). Every function here is pure.

use super::ModbusError;
use rmodbus::client::ModbusRequest;
use rmodbus::ModbusProto;

/// Which framing a link uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Framing {
    /// Serial line: unit id, PDU, CRC-16.
    Rtu,
    /// Modbus TCP: MBAP header, PDU.
    Tcp,
}

impl Framing {
    fn proto(self) -> ModbusProto {
        match self {
            Framing::Rtu => ModbusProto::Rtu,
            Framing::Tcp => ModbusProto::TcpUdp,
        }
    }
}

/// Most bits one read may ask for (Modbus application protocol §6.1).
pub const MAX_READ_BITS: u16 = 2000;
/// Most registers one read may ask for (§6.3).
pub const MAX_READ_REGISTERS: u16 = 125;
/// Most coils one write-multiple may carry (§6.11).
pub const MAX_WRITE_COILS: usize = 1968;
/// Most registers one write-multiple may carry (§6.12).
pub const MAX_WRITE_REGISTERS: usize = 123;

/// One Modbus request. Addresses are 0-based protocol addresses.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Request {
    /// Function 0x01.
    ReadCoils { address: u16, count: u16 },
    /// Function 0x02.
    ReadDiscreteInputs { address: u16, count: u16 },
    /// Function 0x03.
    ReadHoldingRegisters { address: u16, count: u16 },
    /// Function 0x04.
    ReadInputRegisters { address: u16, count: u16 },
    /// Function 0x05.
    WriteSingleCoil { address: u16, value: bool },
    /// Function 0x06.
    WriteSingleRegister { address: u16, value: u16 },
    /// Function 0x0F.
    WriteMultipleCoils { address: u16, values: Vec<bool> },
    /// Function 0x10.
    WriteMultipleRegisters { address: u16, values: Vec<u16> },
}

/// A successful reply.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Response {
    /// The bits read (coils or discrete inputs), exactly as many as asked for.
    Bits(Vec<bool>),
    /// The registers read, exactly as many as asked for.
    Registers(Vec<u16>),
    /// A write was confirmed (the device echoed address and value or count).
    Written,
}

impl Request {
    /// The function code.
    pub fn function(&self) -> u8 {
        match self {
            Request::ReadCoils { .. } => 0x01,
            Request::ReadDiscreteInputs { .. } => 0x02,
            Request::ReadHoldingRegisters { .. } => 0x03,
            Request::ReadInputRegisters { .. } => 0x04,
            Request::WriteSingleCoil { .. } => 0x05,
            Request::WriteSingleRegister { .. } => 0x06,
            Request::WriteMultipleCoils { .. } => 0x0F,
            Request::WriteMultipleRegisters { .. } => 0x10,
        }
    }

    /// The first address the request touches.
    pub fn address(&self) -> u16 {
        match self {
            Request::ReadCoils { address, .. }
            | Request::ReadDiscreteInputs { address, .. }
            | Request::ReadHoldingRegisters { address, .. }
            | Request::ReadInputRegisters { address, .. }
            | Request::WriteSingleCoil { address, .. }
            | Request::WriteSingleRegister { address, .. }
            | Request::WriteMultipleCoils { address, .. }
            | Request::WriteMultipleRegisters { address, .. } => *address,
        }
    }

    /// How many bits or registers the request touches.
    pub fn count(&self) -> usize {
        match self {
            Request::ReadCoils { count, .. }
            | Request::ReadDiscreteInputs { count, .. }
            | Request::ReadHoldingRegisters { count, .. }
            | Request::ReadInputRegisters { count, .. } => usize::from(*count),
            Request::WriteSingleCoil { .. } | Request::WriteSingleRegister { .. } => 1,
            Request::WriteMultipleCoils { values, .. } => values.len(),
            Request::WriteMultipleRegisters { values, .. } => values.len(),
        }
    }

    /// Checks counts against the protocol's limits and the 16-bit address space.
    pub fn validate(&self) -> Result<(), ModbusError> {
        let (lo, hi) = match self {
            Request::ReadCoils { .. } | Request::ReadDiscreteInputs { .. } => (1, usize::from(MAX_READ_BITS)),
            Request::ReadHoldingRegisters { .. } | Request::ReadInputRegisters { .. } => {
                (1, usize::from(MAX_READ_REGISTERS))
            }
            Request::WriteSingleCoil { .. } | Request::WriteSingleRegister { .. } => (1, 1),
            Request::WriteMultipleCoils { .. } => (1, MAX_WRITE_COILS),
            Request::WriteMultipleRegisters { .. } => (1, MAX_WRITE_REGISTERS),
        };
        let n = self.count();
        if n < lo || n > hi {
            return Err(ModbusError::Request(format!(
                "{}: {n} values asked for (a request carries from {lo} to {hi})",
                function_name(self.function())
            )));
        }
        if usize::from(self.address()) + n > 65536 {
            return Err(ModbusError::Request(format!(
                "{}: addresses {} to {} run past 65535",
                function_name(self.function()),
                self.address(),
                usize::from(self.address()) + n - 1
            )));
        }
        Ok(())
    }

    /// The data bytes a read reply must carry (`None` for a write).
    fn expected_byte_count(&self) -> Option<usize> {
        match self {
            Request::ReadCoils { count, .. } | Request::ReadDiscreteInputs { count, .. } => {
                Some(usize::from(*count).div_ceil(8))
            }
            Request::ReadHoldingRegisters { count, .. } | Request::ReadInputRegisters { count, .. } => {
                Some(usize::from(*count) * 2)
            }
            _ => None,
        }
    }

    /// Builds the `rmodbus` request object and the encoded frame.
    fn rmodbus(&self, framing: Framing, unit: u8, transaction: u16) -> Result<(ModbusRequest, Vec<u8>), ModbusError> {
        self.validate()?;
        let mut req = ModbusRequest::new(unit, framing.proto());
        req.tr_id = transaction;
        let mut out = Vec::new();
        let r = match self {
            Request::ReadCoils { address, count } => req.generate_get_coils(*address, *count, &mut out),
            Request::ReadDiscreteInputs { address, count } => req.generate_get_discretes(*address, *count, &mut out),
            Request::ReadHoldingRegisters { address, count } => req.generate_get_holdings(*address, *count, &mut out),
            Request::ReadInputRegisters { address, count } => req.generate_get_inputs(*address, *count, &mut out),
            Request::WriteSingleCoil { address, value } => req.generate_set_coil(*address, *value, &mut out),
            Request::WriteSingleRegister { address, value } => req.generate_set_holding(*address, *value, &mut out),
            Request::WriteMultipleCoils { address, values } => {
                req.generate_set_coils_bulk(*address, values.as_slice(), &mut out)
            }
            Request::WriteMultipleRegisters { address, values } => {
                req.generate_set_holdings_bulk(*address, values, &mut out)
            }
        };
        r.map_err(|e| ModbusError::Request(format!("{}: cannot encode: {e}", function_name(self.function()))))?;
        Ok((req, out))
    }
}

/// Encodes `request` for `unit` (`transaction` is the MBAP transaction id; ignored by RTU).
/// Errors: a count outside the protocol's limits.
pub fn encode(framing: Framing, unit: u8, transaction: u16, request: &Request) -> Result<Vec<u8>, ModbusError> {
    request.rmodbus(framing, unit, transaction).map(|(_, frame)| frame)
}

/// CRC-16/MODBUS (polynomial 0xA001 reflected, initial 0xFFFF) of `bytes`; sent low byte first.
pub fn crc16(bytes: &[u8]) -> u16 {
    let mut crc: u16 = 0xFFFF;
    for &b in bytes {
        crc ^= u16::from(b);
        for _ in 0..8 {
            crc = if crc & 1 != 0 { (crc >> 1) ^ 0xA001 } else { crc >> 1 };
        }
    }
    crc
}

/// What the first bytes of a reply say about its length.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum FrameLength {
    /// Not enough bytes yet to tell.
    NeedMore,
    /// The whole reply is this many bytes.
    Known(usize),
    /// The bytes cannot start a reply to this request (wrong unit, function, protocol id).
    Broken(ModbusError),
}

/// The total length of the reply that starts with `head`, for `request` sent to `unit`.
/// Checks what the header shows as soon as it shows it, so garbage is rejected without waiting.
pub fn reply_length(framing: Framing, unit: u8, request: &Request, head: &[u8]) -> FrameLength {
    let function = request.function();
    let (offset, base) = match framing {
        Framing::Rtu => (0, 2),
        Framing::Tcp => (6, 0),
    };
    if framing == Framing::Tcp {
        if head.len() < 4 {
            return FrameLength::NeedMore;
        }
        if head[2] != 0 || head[3] != 0 {
            return FrameLength::Broken(ModbusError::Malformed(format!(
                "MBAP protocol id {:#06x}, expected 0 (is this a Modbus TCP server?)",
                u16::from_be_bytes([head[2], head[3]])
            )));
        }
        if head.len() < 6 {
            return FrameLength::NeedMore;
        }
        let len = usize::from(u16::from_be_bytes([head[4], head[5]]));
        if !(3..=254).contains(&len) {
            return FrameLength::Broken(ModbusError::Malformed(format!(
                "MBAP length {len} (a reply carries 3 to 254 bytes after the header)"
            )));
        }
        return FrameLength::Known(6 + len);
    }
    // RTU: the header itself carries no length; it follows from the function and byte count.
    if head.is_empty() {
        return FrameLength::NeedMore;
    }
    if head[offset] != unit {
        return FrameLength::Broken(ModbusError::Malformed(format!(
            "reply from unit {}, expected unit {unit}",
            head[offset]
        )));
    }
    if head.len() < offset + 2 {
        return FrameLength::NeedMore;
    }
    let f = head[offset + 1];
    if f == function | 0x80 {
        return FrameLength::Known(offset + 3 + base);
    }
    if f != function {
        return FrameLength::Broken(wrong_function(f, function));
    }
    match request.expected_byte_count() {
        None => FrameLength::Known(offset + 6 + base),
        Some(_) if head.len() < offset + 3 => FrameLength::NeedMore,
        Some(_) => FrameLength::Known(offset + 3 + usize::from(head[offset + 2]) + base),
    }
}

fn wrong_function(found: u8, expected: u8) -> ModbusError {
    ModbusError::Malformed(format!(
        "reply has function {found:#04x}, the request was {expected:#04x} ({})",
        function_name(expected)
    ))
}

/// Checks a complete reply `frame` to `request` and returns its data. `transaction` must match
/// the MBAP transaction id (TCP only).
///
/// Errors: [`ModbusError::Exception`] for an exception reply, [`ModbusError::Crc`] for a bad
/// checksum, [`ModbusError::Malformed`] for anything else that is not the reply asked for
/// (wrong unit, function, length, byte count, echo). Never panics, whatever the bytes.
pub fn decode(
    framing: Framing,
    unit: u8,
    transaction: u16,
    request: &Request,
    frame: &[u8],
) -> Result<Response, ModbusError> {
    let pdu = match framing {
        Framing::Rtu => {
            if frame.len() < 5 {
                return Err(ModbusError::Malformed(format!("RTU reply of {} bytes (at least 5)", frame.len())));
            }
            let (body, crc) = frame.split_at(frame.len() - 2);
            let found = u16::from_le_bytes([crc[0], crc[1]]);
            let expected = crc16(body);
            if found != expected {
                return Err(ModbusError::Crc { expected, found });
            }
            if body[0] != unit {
                return Err(ModbusError::Malformed(format!("reply from unit {}, expected unit {unit}", body[0])));
            }
            &body[1..]
        }
        Framing::Tcp => {
            if frame.len() < 9 {
                return Err(ModbusError::Malformed(format!("TCP reply of {} bytes (at least 9)", frame.len())));
            }
            let tid = u16::from_be_bytes([frame[0], frame[1]]);
            if tid != transaction {
                return Err(ModbusError::Malformed(format!("transaction id {tid}, expected {transaction}")));
            }
            let len = usize::from(u16::from_be_bytes([frame[4], frame[5]]));
            if frame[2] != 0 || frame[3] != 0 || len + 6 != frame.len() {
                return Err(ModbusError::Malformed(format!(
                    "MBAP header says {len} bytes follow, {} do",
                    frame.len() - 6
                )));
            }
            if frame[6] != unit {
                return Err(ModbusError::Malformed(format!("reply from unit {}, expected unit {unit}", frame[6])));
            }
            &frame[7..]
        }
    };
    let function = request.function();
    if pdu[0] == function | 0x80 {
        if pdu.len() != 2 {
            return Err(ModbusError::Malformed(format!("exception reply with {} data bytes (1)", pdu.len() - 1)));
        }
        return Err(ModbusError::Exception { function, code: pdu[1] });
    }
    if pdu[0] != function {
        return Err(wrong_function(pdu[0], function));
    }
    let (req, _) = request.rmodbus(framing, unit, transaction)?;
    match request.expected_byte_count() {
        Some(expected) => {
            let got = usize::from(pdu[1]);
            if got != expected || pdu.len() != 2 + got {
                return Err(ModbusError::Malformed(format!(
                    "{} reply carries {got} data bytes in a {}-byte frame; {} values need {expected}",
                    function_name(function),
                    frame.len(),
                    request.count()
                )));
            }
            // The frame is now known to be exactly what rmodbus expects, so its parsers cannot
            // read past the data.
            let broken = |e: rmodbus::ErrorKind| ModbusError::Malformed(format!("{}: {e}", function_name(function)));
            if matches!(request, Request::ReadCoils { .. } | Request::ReadDiscreteInputs { .. }) {
                let mut bits = Vec::new();
                req.parse_bool(frame, &mut bits).map_err(broken)?;
                Ok(Response::Bits(bits))
            } else {
                let mut regs = Vec::new();
                req.parse_u16(frame, &mut regs).map_err(broken)?;
                Ok(Response::Registers(regs))
            }
        }
        None => {
            if pdu.len() != 5 {
                return Err(ModbusError::Malformed(format!(
                    "{} reply of {} bytes after the function code (4)",
                    function_name(function),
                    pdu.len() - 1
                )));
            }
            let echo_address = u16::from_be_bytes([pdu[1], pdu[2]]);
            let echo_value = u16::from_be_bytes([pdu[3], pdu[4]]);
            let expected_value = match request {
                Request::WriteSingleCoil { value, .. } => {
                    if *value {
                        0xFF00
                    } else {
                        0x0000
                    }
                }
                Request::WriteSingleRegister { value, .. } => *value,
                _ => request.count() as u16,
            };
            if echo_address != request.address() || echo_value != expected_value {
                return Err(ModbusError::Malformed(format!(
                    "{} echo is address {echo_address} value {echo_value:#06x}, the request was address {} value \
                     {expected_value:#06x}",
                    function_name(function),
                    request.address()
                )));
            }
            Ok(Response::Written)
        }
    }
}

/// The function's name as the Modbus specification spells it.
pub fn function_name(function: u8) -> &'static str {
    match function {
        0x01 => "read coils",
        0x02 => "read discrete inputs",
        0x03 => "read holding registers",
        0x04 => "read input registers",
        0x05 => "write single coil",
        0x06 => "write single register",
        0x0F => "write multiple coils",
        0x10 => "write multiple registers",
        _ => "unknown function",
    }
}

/// The exception code's name as the Modbus specification spells it.
pub fn exception_name(code: u8) -> &'static str {
    match code {
        0x01 => "illegal function",
        0x02 => "illegal data address",
        0x03 => "illegal data value",
        0x04 => "server device failure",
        0x05 => "acknowledge",
        0x06 => "server device busy",
        0x08 => "memory parity error",
        0x0A => "gateway path unavailable",
        0x0B => "gateway target device failed to respond",
        _ => "unknown exception",
    }
}
